# The innate reward's units: the fast setting's IVDAC-mix with today's fixed scale (ivdac_mix_fast)
# and with the running per-category return normalisation (configs/ivdac_mix_fast_norm.yaml), on
# the project's utilities and with one category (team) multiplied by 10 or by 0.1. The scaling is
# no env option: run the grid with the study's driver, which reads it from the variant's name:
#   python studies/reward_units/run.py
#   ivrl_report studies/reward_units/results.csv --paired "ivdac_mix_fast_norm[team_x10]" "ivdac_mix_fast_norm[x1]"
name: reward_units
algorithms:
  - ivdac_mix_fast
  - configs/ivdac_mix_fast_norm.yaml
scenarios:
  heterogeneous_melee: 100000
  cooperative_mission: 100000
seeds: [0, 1, 2]
variants:
  x1: []
  team_x10: []
  team_x0.1: []
overrides: [vec_mode=batched, batch_episodes=32, minibatch_episodes=8, minibatch_vtrace=true,
  eval_every=25000, tensorboard=false, torch_threads=1]
reeval_episodes: 200
