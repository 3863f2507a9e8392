# IVDAC-sum: the IVDAC-mix default with V_tot = sum_i V_i (the paper's additive mixer).
# why: the paper's comparison, studies/baselines/
base: ivdac_mix
mixer: sum
