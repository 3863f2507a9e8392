# IVDAC-sum: learned needs network, V_tot = sum_i V_i.
name: ivdac_sum
learner: ivdac
mixer: sum
needs: learned
needs_dist: softmax
needs_grad: advantage
# The innate reward is in utility units (team utility = extrinsic share / unit 0.2), ~5x the
# extrinsic scale; rescale so the entropy bonus weighs as in VDAC (measured: without it the policy
# entropy collapsed and seed 0 plateaued at ~0.7 win rate; with it 0.9 at 30k env steps).
reward_scale: 0.2
