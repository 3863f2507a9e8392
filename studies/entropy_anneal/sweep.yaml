# The entropy anneal (to 0 over 250k env steps: the default ivdac_mix since it was adopted)
# against the unannealed default, VDAC-mix with and without the same anneal, and the halved reward
# scale, on the swarm and the mission, seeds 0-14, 300k env steps. The anneal to a floor
# (ivdac_mix_entfloor) was rejected and left the code: tag notebook.
#   ivrl_sweep studies/entropy_anneal/sweep.yaml --parallel 2
#   ivrl_report studies/entropy_anneal/results.csv --paired ivdac_mix ivdac_mix_noanneal --paired ivdac_mix vdac_mix
name: entropy_anneal
algorithms:
  - ivdac_mix
  - configs/ivdac_mix_noanneal.yaml
  - vdac_mix
  - configs/vdac_mix_entanneal.yaml
  - configs/ivdac_mix_rs01.yaml
scenarios:
  close_quarters_swarm: 300000
  cooperative_mission: 300000
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]
overrides: [eval_every=10000, tensorboard=false, vec_mode=batched]
reeval_episodes: 200
