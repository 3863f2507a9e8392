# VDAC-mix with the policy entropy bonus annealed linearly to 0 over 250k env steps: the control
# of ivdac_mix_entanneal (issue 8 study, 2026-12-17), so that the anneal's effect on the
# swarm's greedy policy can be told apart from the needs network's.
base: vdac_mix
entropy_anneal_steps: 250000
