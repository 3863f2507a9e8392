# IVDAC-mix with the paper-literal needs objective L_w = -(w . A_vec) (Eq. needs_grd, the
# reference IVRL form) and no extrinsic reward: kept as its own algorithm for the ablation of the
# needs objective (before issue 8 this was ivdac_mix).
base: ivdac_mix
needs_grad: advantage
needs_lr_scale: 1.0
needs_warmup_steps: 0
beta_extrinsic: 0.0
# measured before the default's entropy anneal (2026-12-19), and kept so
entropy_anneal_steps: 0
