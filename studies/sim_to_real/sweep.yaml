# The checkpoints the gap is measured on: IVDAC-mix on procedural_mission, seeds 0-2, exactly the
# procedural comparison's runs of these seeds (its settings, budget and 200-episode
# re-evaluation; training is deterministic per seed, so the rows match that table's).
#   ivrl_sweep studies/sim_to_real/sweep.yaml --parallel 1     (results.csv beside it)
#   PYTHONPATH=. python studies/sim_to_real/gap.py runs/sweeps/sim_to_real/ivdac_mix_procedural_mission_s{0,1,2}
name: sim_to_real
algorithms: [ivdac_mix]
scenarios:
  procedural_mission: 600000
seeds: [0, 1, 2]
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
