# IVDAC-mix's mirror-descent needs objective without the extrinsic reward in the policy's reward
# (the needs study's ablation of beta_extrinsic).
base: ivdac_mix
beta_extrinsic: 0.0
# measured before the default's entropy anneal (2026-12-19), and kept so
entropy_anneal_steps: 0
