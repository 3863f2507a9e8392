# IVDAC-mix with Dirichlet-sampled needs weights and the score-function needs gradient
# -log omega(w|o) A (the paper's stochastic needs policy).
base: ivdac_mix_paper
needs_dist: dirichlet
needs_grad: score
