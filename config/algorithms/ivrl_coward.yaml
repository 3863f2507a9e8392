# Fixed-character IVRL (coward): needs weights fixed to the coward preset (config/needs.yaml),
# innate-value reward, monotonic mixer.
name: ivrl_coward
learner: ivdac
mixer: qmix
needs: fixed
character: coward
