# The 15-seed draws of the mission and the swarm (seeds 3-14; seeds 0-2 and melee seeds 3-4 are
# sweep.yaml's): writes evalown_15.csv beside this file.
#   ivrl_sweep studies/evalown/evalown_15.yaml --parallel 2
#   ivrl_report studies/evalown/results.csv studies/evalown/evalown_15.csv --paired ivdac_mix_noanneal vdac_mix
name: evalown
algorithms: [configs/ivdac_mix_noanneal.yaml, vdac_mix]
scenarios:
  close_quarters_swarm: 300000
  cooperative_mission: 300000
seeds: [3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]
overrides: [eval_every=10000, tensorboard=false, vec_mode=batched]
reeval_episodes: 200
