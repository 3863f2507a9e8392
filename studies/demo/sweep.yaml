# The fast-path proxy of the three-minute main job: the demo's network (ivdac_mix_fast, frames)
# against the GRU default, with the demo's step size and update rate (lr 1e-3, an update every 4
# episodes), heterogeneous_melee seeds 0-12, 35k env steps (the demo's budget). The proxy figure
# of the README is each run's training win rate at the end (the last row of its train.csv);
# the results table adds the 200-episode greedy re-evaluation. The demo itself: bash scripts/demo.sh.
#   ivrl_sweep studies/demo/sweep.yaml --parallel 2
name: demo
algorithms: [ivdac_mix_fast, ivdac_mix]
scenarios:
  heterogeneous_melee: 35000
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
overrides: [batch_episodes=4, algo.lr=0.001, log_every=5000, eval_every=5000, tensorboard=false]
reeval_episodes: 200
