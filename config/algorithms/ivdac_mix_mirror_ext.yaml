# IVDAC-mix with the mirror-descent needs objective: the needs network is fitted (KL) to
# w* ∝ p · exp(Â / λ), Â = per-category advantages standardised over live agent-steps, p = the
# Neutral prior: a bounded tilt with an interior optimum that no category can win by its scale,
# learned 10x slower than the critic (needs_lr_scale) after a critic warm-up.
name: ivdac_mix_mirror_ext
learner: ivdac
mixer: qmix
needs: learned
needs_dist: softmax
needs_grad: mirror
needs_temperature: 1.0
needs_lr_scale: 0.1
needs_warmup_steps: 10000
reward_scale: 0.2
# + the extrinsic team reward in the policy's reward (LIIR's proxy reward r_ex + r_in): the win bonus
# that the innate categories do not carry (measured: without it seed 0 oscillates between
# finished fights and time-limit draws, runs/needs eval.csv ep_len 55 vs 80).
beta_extrinsic: 1.0
