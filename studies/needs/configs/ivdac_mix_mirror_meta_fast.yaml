# Rejected candidate (issue 8; melee seeds 0-1 0.545 / 0.900 against the default's 0.930 / 0.975).
# ivdac_mix_mirror_meta whose mean weights arrive early: the learned prior p_k moves 5x faster
# (lr x 100) and the needs network tracks the mirror target around it at the critic's learning
# rate (needs_lr_scale 1, the default's 0.1 left the weights far behind the prior: on
# cooperative_mission tuning seeds 3-4, prior team weight 0.83 at 65k env steps, the network's
# 0.34). Tuning (seeds 3-4, 300k): re-evaluated win 0.615 / 0.780 against VDAC-mix's 0.735 /
# 0.755; seeds 0-2: 0.880 / 0.680 / 0.705 against 0.815 / 0.620 / 0.875 (docs/results/README.md,
# "The mean weights early").
base: ivdac_mix_mirror_meta
needs_lr_scale: 1.0
needs_prior_lr_scale: 100.0
