# VDAC-mix baseline: no needs network, extrinsic team reward, monotonic mixer.
name: vdac_mix
learner: ivdac
mixer: qmix
needs: none
