# Issue 8's criteria with the evaluations in arenas of their own: the default of the time
# (ivdac_mix_noanneal: extrinsic weight 5, no entropy anneal) and VDAC-mix on every scenario's
# criterion seeds (melee 0-4 x 500k, swarm and mission 0-2 x 300k, long range 0-2 x 500k; the
# study's 15-seed mission and swarm draws add seeds 3-14: evalown_15.yaml).
#   ivrl_sweep studies/evalown/sweep.yaml --parallel 2
#   ivrl_report studies/evalown/results.csv --paired ivdac_mix_noanneal vdac_mix
name: evalown
algorithms: [configs/ivdac_mix_noanneal.yaml, vdac_mix]
scenarios:
  heterogeneous_melee: 500000
  close_quarters_swarm: 300000
  cooperative_mission: 300000
  homogeneous_long_range: 500000
seeds: [0, 1, 2]
overrides: [eval_every=10000, tensorboard=false, vec_mode=batched]
reeval_episodes: 200
