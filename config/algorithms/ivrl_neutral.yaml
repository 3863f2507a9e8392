# Fixed-character IVRL (neutral): needs weights fixed to the neutral preset (config/needs.yaml),
# innate-value reward, monotonic mixer.
name: ivrl_neutral
learner: ivdac
mixer: qmix
needs: fixed
character: neutral
# The innate reward is in utility units (team utility = extrinsic share / unit 0.2), ~5x the
# extrinsic scale; rescale so the entropy bonus weighs as in VDAC (measured: without it the policy
# entropy collapsed and seed 0 plateaued at ~0.7 win rate; with it 0.9 at 30k env steps).
reward_scale: 0.2
