# IVDAC-mix with the paper-literal needs objective -(w . A_vec) and the innate reward alone.
# why: the ablation of the needs objective, studies/needs/
base: ivdac_mix
needs_grad: advantage
needs_lr_scale: 1.0
needs_warmup_steps: 0
beta_extrinsic: 0.0
entropy_anneal_steps: 0
