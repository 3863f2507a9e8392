# Paper-literal needs objective + a KL pull of the needs weights towards the needs_init prior
# (uniform = Neutral): the first attempt at stabilising the needs (issue 8 ablation).
base: ivdac_mix_paper
needs_kl_coef: 0.05
