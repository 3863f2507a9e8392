# VDAC-sum baseline: no needs network, extrinsic team reward, V_tot = sum_i V_i.
name: vdac_sum
learner: ivdac
mixer: sum
needs: none
