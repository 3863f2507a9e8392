# IVDAC-mix with Dirichlet-sampled needs weights and the score-function needs gradient.
name: ivdac_mix_dirichlet
learner: ivdac
mixer: qmix
needs: learned
needs_dist: dirichlet
needs_grad: score
# The innate reward is in utility units (team utility = extrinsic share / unit 0.2), ~5x the
# extrinsic scale; rescale so the entropy bonus weighs as in VDAC (measured: without it the policy
# entropy collapsed and seed 0 plateaued at ~0.7 win rate; with it 0.9 at 30k env steps).
reward_scale: 0.2
