# IVDAC-mix: learned needs network, monotonic QMIX-style mixer over the local innate values.
name: ivdac_mix
learner: ivdac
mixer: qmix
needs: learned
needs_dist: softmax
needs_grad: advantage
