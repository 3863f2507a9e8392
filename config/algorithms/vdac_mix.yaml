# VDAC-mix: no needs network, the extrinsic team reward, a monotonic mixer.
# why: the paper's baseline, studies/baselines/
name: vdac_mix
learner: vdac
mixer: qmix
