# IVDAC-mix with extrinsic-anchored needs (a first-order LIIR / LIRPG meta-gradient): an
# extrinsic team critic (VDAC-style, same mixer) scores the policy step the innate reward causes,
# and the needs network moves the innate return where that step raises the extrinsic objective,
# so it cannot inflate its own reward. A small KL to the Neutral prior keeps the optimum interior.
base: ivdac_mix_paper
needs_grad: meta
needs_kl_coef: 0.01
