# VDAC-sum: no needs network, the extrinsic team reward, V_tot = sum_i V_i (studies/baselines/).
name: vdac_sum
learner: ivdac
mixer: sum
needs: none
