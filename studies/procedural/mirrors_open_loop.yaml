# The open-loop check on the fixed mirrors, for reference beside the procedural scenarios:
# vdac_mix seeing everything (default) and only [agent id, t] (open_loop), seed 0, 200k env
# steps (the baselines study's budget), the comparison's settings.
#   ivrl_sweep studies/procedural/mirrors_open_loop.yaml --parallel 2
name: mirrors_open_loop
algorithms: [vdac_mix]
scenarios:
  heterogeneous_melee: 200000
  homogeneous_long_range: 200000
  outnumbered_long_range: 200000
  close_quarters_swarm: 200000
  cooperative_mission: 200000
seeds: [0]
variants:
  default: []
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
