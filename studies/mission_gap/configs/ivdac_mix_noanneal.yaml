# The IVDAC-mix default of 2026-12-17 .. 2026-12-19 (the extrinsic weight 5, no entropy anneal):
# the ablation of the default's entropy anneal, and the config of the tables of that time that name
# ivdac_mix (docs/results: *_evalown*, *_ext5*, the character priors "on the default since
# 2026-12-17", the demo figures of 2026-12-17 .. 2026-12-19).
base: ivdac_mix
entropy_anneal_steps: 0
