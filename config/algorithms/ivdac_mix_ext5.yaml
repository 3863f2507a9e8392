# The stable-needs study's mission candidate with the extrinsic team reward weighted 5x in the
# policy's reward (r = w . u + 5 r_ex): the IVDAC-mix default since 2026-12-17. Kept so that the
# study's ext5 runs and tables (docs/results/*_ext5*) resolve.
base: ivdac_mix
beta_extrinsic: 5.0
