# IVDAC-mix with Dirichlet-sampled needs weights and the score-function needs gradient.
name: ivdac_mix_dirichlet
learner: ivdac
mixer: qmix
needs: learned
needs_dist: dirichlet
needs_grad: score
