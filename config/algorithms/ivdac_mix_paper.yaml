# IVDAC-mix with the paper-literal needs objective L_w = -(w . A_vec) (Eq. needs_grd, the
# reference IVRL form): kept as its own algorithm for the ablation of the needs objective.
name: ivdac_mix_paper
learner: ivdac
mixer: qmix
needs: learned
needs_dist: softmax
needs_grad: advantage
# The innate reward is in utility units (team utility = extrinsic share / unit 0.2), ~5x the
# extrinsic scale; rescale so the entropy bonus weighs as in VDAC (measured: without it the policy
# entropy collapsed and seed 0 plateaued at ~0.7 win rate; with it 0.9 at 30k env steps).
reward_scale: 0.2
