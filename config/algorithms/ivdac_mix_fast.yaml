# The fast setting's network: ivdac_mix_ff seeing the last 3 observations (frame stacking).
# why: studies/fast_setting/ (with config/train_fast.yaml)
base: ivdac_mix_ff
model:
  frames: 3
