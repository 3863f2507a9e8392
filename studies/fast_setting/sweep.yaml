# Learning per env step of the fast setting (config/train_fast.yaml: ivdac_mix_fast, 32 batched
# arenas, 4 V-trace-corrected updates of 8 episodes per collection), the same without the stacked
# frames (ivdac_mix_ff) and the GRU default, heterogeneous_melee seeds 0-9, 150k env steps (the
# reporting runs). A variant's `algorithm=` picks its network. Learning per env step is the mean
# greedy win rate over a run's evaluations:
#   ivrl_sweep studies/fast_setting/sweep.yaml --parallel 2
#   ivrl_report studies/fast_setting/results.csv --paired "ivdac_mix[fast_frames]" ivdac_mix --metric mean_win
name: fast_setting
algorithms: [ivdac_mix]
scenarios:
  heterogeneous_melee: 150000
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
variants:
  default: [vec_mode=batched]
  fast_vtrace: [algorithm=ivdac_mix_ff, vec_mode=batched, batch_episodes=32, minibatch_episodes=8, minibatch_vtrace=true]
  fast_frames: [algorithm=ivdac_mix_fast, vec_mode=batched, batch_episodes=32, minibatch_episodes=8, minibatch_vtrace=true]
overrides: [eval_every=10000, tensorboard=false]
reeval_episodes: 0
