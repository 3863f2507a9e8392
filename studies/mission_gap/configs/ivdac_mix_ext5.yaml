# The stable-needs study's mission candidate with the extrinsic team reward weighted 5x in the
# policy's reward (r = w . u + 5 r_ex): the IVDAC-mix default of 2026-12-17 .. 2026-12-19, before
# the entropy anneal. Kept so that the study's ext5 runs and tables (docs/results/*_ext5*) resolve.
base: ivdac_mix_noanneal
beta_extrinsic: 5.0
