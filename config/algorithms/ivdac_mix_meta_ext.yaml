# IVDAC-mix with extrinsic-anchored needs (a first-order LIIR / LIRPG meta-gradient): an
# extrinsic team critic (VDAC-style, same mixer) scores the policy step the innate reward causes,
# and the needs network moves the innate return where that step raises the extrinsic objective,
# so it cannot inflate its own reward. A small KL to the Neutral prior keeps the optimum interior.
name: ivdac_mix_meta_ext
learner: ivdac
mixer: qmix
needs: learned
needs_dist: softmax
needs_grad: meta
needs_kl_coef: 0.01
reward_scale: 0.2
# + the extrinsic team reward in the policy's reward (LIIR's proxy reward r_ex + r_in): the win bonus
# that the innate categories do not carry (measured: without it seed 0 oscillates between
# finished fights and time-limit draws, runs/needs eval.csv ep_len 55 vs 80).
beta_extrinsic: 1.0
