# The needs study's name for the IVDAC-mix default of 2026-12-10 .. 2026-12-17 (mirror-descent needs
# target + the extrinsic reward at weight 1): kept so that the study's runs and tables (runs/needs*,
# docs/results; those before 2026-12-17 that name ivdac_mix) resolve. The default now weighs the
# extrinsic reward 5x.
base: ivdac_mix
beta_extrinsic: 1.0
# measured before the default's entropy anneal (2026-12-19), and kept so
entropy_anneal_steps: 0
