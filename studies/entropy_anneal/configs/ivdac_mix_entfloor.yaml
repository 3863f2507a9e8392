# The default with the policy entropy bonus annealed linearly to 0.3 x entropy_coef over 250k env
# steps and held there (issue 8 study, 2026-12-18; rejected). Why tried: the anneal to 0
# (ivdac_mix_entanneal) trains the swarm's greedy freeze away (+0.30 paired, 15 seeds) but costs
# the mission 0.07, whose policies still improve at the end of the budget. Result (seeds 0-14 x
# 300k): between the two on both scenarios, swarm +0.151 and mission -0.050 paired against the
# default, neither separated from 0 (docs/results/README.md). 0.3 was set before any run.
base: ivdac_mix_entanneal
entropy_anneal_final: 0.3
