# The learners whose policy averages the study compared: the default of the time
# (ivdac_mix_noanneal) and VDAC-mix, cooperative_mission seeds 0-14 and close_quarters_swarm
# seeds 0-14, 300k env steps. Averaging does not change training, so these are the study's
# learner rows. The averages themselves (algo.policy_average_rate, learning/averaging.py and
# policy_average_study.py) were rejected and left the code: tag notebook (README).
#   ivrl_sweep studies/policy_average/sweep.yaml --parallel 2
name: policy_average
algorithms: [configs/ivdac_mix_noanneal.yaml, vdac_mix]
scenarios:
  cooperative_mission: 300000
  close_quarters_swarm: 300000
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]
overrides: [eval_every=10000, tensorboard=false, vec_mode=batched]
reeval_episodes: 200
