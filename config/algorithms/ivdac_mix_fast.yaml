# The fast setting's network (with config/train_fast.yaml): ivdac_mix_ff seeing the last 3
# observations, newest first (why: studies/fast_setting/).
base: ivdac_mix_ff
model:
  frames: 3
