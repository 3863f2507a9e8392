# The meta-gradient needs objective + the extrinsic team reward in the policy's reward.
base: ivdac_mix_meta
beta_extrinsic: 1.0
