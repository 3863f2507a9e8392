# The study's name for the policy entropy bonus annealed linearly to 0 over 250k env steps (issue 8,
# 2026-12-17), the IVDAC-mix default since 2026-12-19 (the reason is in ivdac_mix.yaml): kept so
# that its tables (docs/results/*_entanneal*, mission_*_2026-12-19*) resolve. The same config as
# ivdac_mix now.
base: ivdac_mix
entropy_anneal_steps: 250000
