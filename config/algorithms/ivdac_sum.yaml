# IVDAC-sum: learned needs network, V_tot = sum_i V_i.
name: ivdac_sum
learner: ivdac
mixer: sum
needs: learned
needs_dist: softmax
needs_grad: advantage
