# Paper-literal needs objective with the needs learning rate annealed linearly to 0 over 100k env
# steps (a stabilisation attempt of the needs study; it did not prevent the collapse).
base: ivdac_mix_paper
needs_lr_anneal_steps: 100000
