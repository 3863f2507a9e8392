# Rejected candidate (issue 8; cooperative_mission seeds 0-2: 0.715 / 0.435 / 0.365 against the
# default's 0.875 / 0.470 / 0.335; docs/results/README.md, "Scale or weights?", "The extrinsic share
# in the local values").
# The default (ivdac_mix) with the extrinsic share valued in the local values: the policy's reward
# is r_t = sum_i w_i . u_i + beta * extrinsic, and V_i = w . V_i^vec + V_i^ext values all of it
# (V_i^ext: each live robot's equal share of the extrinsic term). Without it V_i = w . V_i^vec
# values only the innate part, and the mixer has to make up the extrinsic return from a mixture of
# categories that it cannot unmix.
base: ivdac_mix
extrinsic_value: true
# Measured on the default of its day (extrinsic weight 1); pinned so that its tables resolve.
beta_extrinsic: 1.0
# measured before the default's entropy anneal (2026-12-19), and kept so
entropy_anneal_steps: 0
