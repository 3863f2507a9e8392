# IVDAC-mix with feed-forward trunks instead of the GRU (each update computes only the rows a loss
# reads, so many batched arenas collect at once): the base of ivdac_mix_fast (studies/fast_setting/).
base: ivdac_mix
model:
  arch: mlp
