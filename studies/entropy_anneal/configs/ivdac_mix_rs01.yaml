# IVDAC-mix with the policy's reward scaled by 0.1 instead of 0.2 (issue 8 study, 2026-12-17):
# with the extrinsic weight 5 the reward IVDAC-mix learns from is ~2x VDAC-mix's on
# close_quarters_swarm (per episode 0.2 x (76 + 5 x 14.6) = 30 against 15, runs of
# docs/results/close_quarters_swarm_evalown_15), so its entropy bonus weighs half and its policy
# entropy ends lower (1.02 against 1.22). 0.1 restores the swarm's balance.
base: ivdac_mix
reward_scale: 0.1
# measured before the default's entropy anneal (2026-12-19), and kept so
entropy_anneal_steps: 0
