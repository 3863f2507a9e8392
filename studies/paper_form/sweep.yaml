# The paper-form IVDAC-mix (the needs objective of Eq. needs_grd, now ivdac_mix_paper) against
# VDAC-mix and fixed Neutral weights, re-run on this commit's code (dead robots masked since, the
# evaluations in arenas of their own: the rows differ in detail from the study's tables, which
# ran at the commits its README names; exact rows: tag notebook and the recorded commands).
#   ivrl_sweep studies/paper_form/sweep.yaml --parallel 2
#   ivrl_report studies/paper_form/results.csv --paired ivdac_mix_paper vdac_mix
name: paper_form
algorithms: [ivdac_mix_paper, vdac_mix, ivrl_neutral]
scenarios:
  homogeneous_long_range: 500000
  heterogeneous_melee: 200000
seeds: [0, 1, 2]
overrides: [eval_every=10000, tensorboard=false]
reeval_episodes: 200
