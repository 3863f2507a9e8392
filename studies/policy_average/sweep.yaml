# Policy averaging as the trainer's option (algo.policy_average_rate 0.1) against the learner, on
# the default of its time (ivdac_mix_noanneal) and VDAC-mix, mission seeds 0-14 and swarm seeds
# 0-2, 300k env steps. With the option on, the periodic evaluations run the average, so its
# training is another draw of the learner's: the study's paired figures come from
# policy_average_study.py (one training run, every rate re-evaluated at the end; README).
#   ivrl_sweep studies/policy_average/sweep.yaml --parallel 2
#   ivrl_report studies/policy_average/results.csv --paired "ivdac_mix_noanneal[average_0.1]" ivdac_mix_noanneal
name: policy_average
algorithms: [configs/ivdac_mix_noanneal.yaml, vdac_mix]
scenarios:
  cooperative_mission: 300000
  close_quarters_swarm: 300000
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]
variants:
  default: []
  average_0.1: [algo.policy_average_rate=0.1]
overrides: [eval_every=10000, tensorboard=false, vec_mode=batched]
reeval_episodes: 200
