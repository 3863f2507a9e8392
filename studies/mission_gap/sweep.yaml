# The mission gap on the drive-form energy need: the weight-1 default, the extrinsic weight 5
# (ivdac_mix_ext5: the default of 2026-12-17, before the entropy anneal), fixed Neutral weights +
# the extrinsic reward, and VDAC-mix on cooperative_mission seeds 0-14, 300k env steps.
# The extrinsic-value head (ivdac_mix_extvalue) was rejected and left the code: tag notebook.
#   ivrl_sweep studies/mission_gap/sweep.yaml --parallel 2
#   ivrl_report studies/mission_gap/results.csv --paired ivdac_mix_ext5 vdac_mix
name: mission_gap
algorithms:
  - configs/ivdac_mix_mirror_ext.yaml
  - configs/ivdac_mix_ext5.yaml
  - configs/ivrl_neutral_ext.yaml
  - vdac_mix
scenarios:
  cooperative_mission: 300000
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]
overrides: [eval_every=10000, tensorboard=false, vec_mode=batched]
reeval_episodes: 200
