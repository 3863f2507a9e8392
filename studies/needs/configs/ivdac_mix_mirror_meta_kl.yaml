# ivdac_mix_mirror_meta with a 10x stronger pull of the learned prior to the character (KL 0.1):
# with 0.01 the prior went to a corner on cooperative_mission (team 0.99 by 200k, tuning seeds
# 3-4), which is the corner solution the stable-needs study set out to avoid.
base: ivdac_mix_mirror_meta
needs_kl_coef: 0.1
