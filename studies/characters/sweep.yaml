# The character priors on the present default: Coward, Neutral (the default) and Reckless priors
# of the needs objective, heterogeneous_melee seeds 0-1, 500k env steps (the study's command of
# the annealed default, as a sweep).
#   ivrl_sweep studies/characters/sweep.yaml --parallel 2
name: characters
algorithms: [configs/ivdac_mix_coward.yaml, ivdac_mix, configs/ivdac_mix_reckless.yaml]
scenarios:
  heterogeneous_melee: 500000
seeds: [0, 1]
overrides: [eval_every=10000, tensorboard=false, vec_mode=batched]
reeval_episodes: 200
