# IVDAC-sum: learned needs network, V_tot = sum_i V_i; the needs objective and rewards of the
# IVDAC-mix default (one needs objective for the IVDAC family).
base: ivdac_mix
mixer: sum
