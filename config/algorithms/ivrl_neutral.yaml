# Fixed-character IVRL (neutral): needs weights fixed to the neutral preset (config/needs.yaml),
# innate-value reward, monotonic mixer.
name: ivrl_neutral
learner: ivdac
mixer: qmix
needs: fixed
character: neutral
