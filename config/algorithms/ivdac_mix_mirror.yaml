# IVDAC-mix's mirror-descent needs objective without the extrinsic reward in the policy's reward
# (the needs study's ablation of beta_extrinsic).
base: ivdac_mix
beta_extrinsic: 0.0
