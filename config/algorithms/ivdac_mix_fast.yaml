# The fast trainer's network (issue 11): ivdac_mix_ff's feed-forward trunks that see the last 3
# observations (frame stacking, newest first), a memory in place of the GRU's at the cost of a
# wider first layer. With config/train_fast.yaml (32 batched arenas, 4 V-trace-corrected updates
# of 8 episodes per collection) it learns per env step as the GRU default does on
# heterogeneous_melee at ~3.2x its env steps per second: docs/results/README.md ("Speed").
# Frames 2 / 3 / 4 were tried on tuning seeds 10-14 (mean win 0.66 / 0.74 / 0.74).
base: ivdac_mix_ff
model:
  frames: 3
