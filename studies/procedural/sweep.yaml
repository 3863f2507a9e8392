# The comparison on the procedural scenarios: the 8 algorithms x 3 procedural scenarios x 5
# seeds, 200-episode greedy re-evaluations. Every algorithm runs the fast setting's collection
# and network (32 batched arenas, 4 updates of 8 episodes, feed-forward trunks over the last 3
# observations), so all eight see the same inputs and the campaign fits this machine; why, and
# the budget: README.md.
#   ivrl_sweep studies/procedural/sweep.yaml --parallel 2     (results.csv, curves.csv beside it)
#   ivrl_report studies/procedural/results.csv                (results.md, img/)
name: procedural
algorithms: [vdac_mix, mappo, ivdac_mix, ivdac_sum, qmix, vdn, coma, ia2c]
scenarios:
  procedural_melee: 1000000
  procedural_long_range: 1000000
  procedural_mission: 600000
seeds: [0, 1, 2, 3, 4]
overrides:
  - vec_mode=batched
  - batch_episodes=32
  - minibatch_episodes=8
  - minibatch_vtrace=true
  - algo.model.arch=mlp
  - algo.model.frames=3
  - eval_every=50000
  - checkpoint_every=100000
  - tensorboard=false
reeval_episodes: 200
