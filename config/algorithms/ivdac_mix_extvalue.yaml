# The default (ivdac_mix) with the extrinsic share valued in the local values: the policy's reward
# is r_t = sum_i w_i . u_i + beta * extrinsic, and V_i = w . V_i^vec + V_i^ext values all of it
# (V_i^ext: each live robot's equal share of the extrinsic term). Without it V_i = w . V_i^vec
# values only the innate part, and the mixer has to make up the extrinsic return from a mixture of
# categories that it cannot unmix (issue 8, docs/results "The extrinsic share in V_i").
base: ivdac_mix
extrinsic_value: true
