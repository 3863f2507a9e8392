# VDAC-mix: no needs network, the extrinsic team reward, a monotonic mixer (studies/baselines/).
name: vdac_mix
learner: ivdac
mixer: qmix
needs: none
