# The ablation table of the needs study (heterogeneous_melee, tuning seeds 0-4, 500k env steps):
# the paper-literal objective, the mirror objective without and with the extrinsic reward (weight
# 1: the default the study chose), fixed Neutral weights + the extrinsic reward (the control),
# VDAC-mix, and the present default. The meta-gradient candidates (ivdac_mix_meta*, mirror_meta*,
# mirror_team) were rejected and left the code: tag notebook (README).
#   ivrl_sweep studies/needs/sweep.yaml --parallel 2
#   ivrl_report studies/needs/results.csv --paired ivdac_mix_mirror_ext vdac_mix
name: needs
algorithms:
  - ivdac_mix_paper
  - configs/ivdac_mix_mirror.yaml
  - configs/ivdac_mix_mirror_ext.yaml
  - configs/ivrl_neutral_ext.yaml
  - vdac_mix
  - ivdac_mix
scenarios:
  heterogeneous_melee: 500000
seeds: [0, 1, 2, 3, 4]
overrides: [eval_every=10000, tensorboard=false]
reeval_episodes: 200
