# VDAC-sum: no needs network, the extrinsic team reward, V_tot = sum_i V_i.
# why: the paper's baseline, studies/baselines/
name: vdac_sum
learner: vdac
mixer: sum
