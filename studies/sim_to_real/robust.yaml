# The same runs trained with domain randomisation (sim/robustness.py) at what bridge_noisy varies:
# odometry noise 0.05 m on every robot's position in the observations, and the 0.1 s command
# latency of a 0.5 s step as the previous action applied again in 20% of the steps; robust_motion
# adds the stand-in bases' motion models (robustness.base_motion, limits jittered +-20%).
#   ivrl_sweep studies/sim_to_real/robust.yaml --parallel 1     (robust.csv beside it)
#   PYTHONPATH=. python studies/sim_to_real/gap.py runs/sweeps/sim_to_real/ivdac_mix_procedural_mission_s{0,1,2}_robust
name: sim_to_real
algorithms: [ivdac_mix]
scenarios:
  procedural_mission: 600000
seeds: [0, 1, 2]
variants:
  robust: [env_overrides.robustness.obs_pos_noise=0.05, env_overrides.robustness.action_repeat=0.2]
  # ... and the bases' motion models (base_motion), their limits jittered +-20% per robot
  robust_motion: [env_overrides.robustness.obs_pos_noise=0.05, env_overrides.robustness.action_repeat=0.2, env_overrides.robustness.base_motion=true, env_overrides.robustness.motion_jitter=0.2]
  # ... trained on standin_base's own bases (its motion, goal following and stops), nothing else
  standin: [env_overrides.robustness.standin_bases=true]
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
