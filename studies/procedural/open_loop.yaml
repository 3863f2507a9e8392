# SMACv2's open-loop check on the procedural scenarios: vdac_mix and mappo seeing only
# [one-hot agent id, t / episode_limit], seeds 0-2, the comparison's settings and budget; their
# closed-loop twins are sweep.yaml's runs of the same seeds.
#   ivrl_sweep studies/procedural/open_loop.yaml --parallel 2   (open_loop.csv beside it)
name: procedural_open_loop
algorithms: [vdac_mix, mappo]
scenarios:
  procedural_melee: 1000000
  procedural_long_range: 1000000
  procedural_mission: 600000
seeds: [0, 1, 2]
variants:
  open_loop: [env_overrides.open_loop=true]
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
