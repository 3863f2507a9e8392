# The paper's comparison (issue 13): IVDAC-mix / IVDAC-sum against VDAC-mix and the baselines
# on the three SMAC mirrors and the asymmetric 5m_vs_6m mirror, 5 seeds, 200k env steps per run
# (the least the issue allows: 160 runs are ~3.6 CPU-hours on this 2-core machine).
#   ivrl_sweep studies/baselines/sweep.yaml --parallel 2     (results.csv, curves.csv beside it)
#   ivrl_report studies/baselines/results.csv                (results.md, img/)
# Its runs go to runs/sweeps/baselines_study/ (the name the campaign's run folders have).
name: baselines_study
algorithms: [ivdac_mix, ivdac_sum, vdac_mix, qmix, vdn, coma, ia2c, mappo]
scenarios:
  homogeneous_long_range: 200000
  heterogeneous_melee: 200000
  close_quarters_swarm: 200000
  outnumbered_long_range: 200000
seeds: [0, 1, 2, 3, 4]
overrides: [eval_every=10000, tensorboard=false, checkpoint_every=50000]
reeval_episodes: 200
