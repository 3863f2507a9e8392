# IVDAC-mix + KL(w(o) || Neutral) on the learned needs weights (needs_kl_coef). With a linear needs
# objective w . A_vec the regularised optimum is w ∝ p * exp(A_vec / needs_kl_coef): a bounded tilt
# of the character prior p instead of a drift to a corner of the simplex.
name: ivdac_mix_kl
learner: ivdac
mixer: qmix
needs: learned
needs_dist: softmax
needs_grad: advantage
reward_scale: 0.2
needs_kl_coef: 0.05
