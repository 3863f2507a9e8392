# Fixed Neutral needs + the extrinsic team reward in the policy's reward: the control of the needs
# study (what the learned needs network adds over fixed weights with the same rewards).
base: ivrl_neutral
beta_extrinsic: 1.0
