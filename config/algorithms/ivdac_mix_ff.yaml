# IVDAC-mix with feed-forward trunks instead of the GRU: the base of ivdac_mix_fast.
# why: an update computes only the rows a loss reads, so batched arenas pay: studies/fast_setting/
base: ivdac_mix
model:
  arch: mlp
