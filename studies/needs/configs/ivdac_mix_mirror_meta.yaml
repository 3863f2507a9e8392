# The IVDAC-mix default's mirror target w* ∝ p_k · exp(Â / λ), around a learned prior p_k per
# robot kind: the tilt (where a need pays, per observation) comes from the innate advantages as in
# the default, the mean weights from the extrinsic-anchored meta-gradient of ivdac_mix_meta
# (LIIR / LIRPG), which the standardised tilt cannot move (docs/results/README.md, "What the
# weights do"). KL(p_k || needs_init) 0.01 keeps the prior interior; the prior is K logits per
# kind, so it gets its own, larger step size (lr x 20).
base: ivdac_mix
needs_grad: mirror_meta
needs_kl_coef: 0.01
needs_prior_lr_scale: 20.0
# Measured on the default of its day (extrinsic weight 1); pinned so that its tables resolve.
beta_extrinsic: 1.0
# measured before the default's entropy anneal (2026-12-19), and kept so
entropy_anneal_steps: 0
