# IVDAC-mix with feed-forward trunks (fc -> ReLU -> fc -> ReLU -> head) instead of the GRU: the
# fast trainer's network (issue 11). A feed-forward update computes only the rows a loss reads
# (live robots on real steps) and costs the same per env step at any batch size, so with
# vec_mode: batched many arenas collect at once; minibatch_episodes keeps the updates per env step
# of the default. Learning curves against the GRU default: docs/results/README.md ("Speed").
base: ivdac_mix
name: ivdac_mix_ff
model:
  arch: mlp
