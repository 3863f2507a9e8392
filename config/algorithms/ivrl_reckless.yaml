# Fixed-character IVRL (reckless): needs weights fixed to the reckless preset (config/needs.yaml),
# innate-value reward, monotonic mixer.
name: ivrl_reckless
learner: ivdac
mixer: qmix
needs: fixed
character: reckless
