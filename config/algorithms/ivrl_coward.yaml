# Fixed-character IVRL (coward): the needs weights fixed to the coward preset of config/needs.yaml,
# the innate reward scaled as the default's (why: studies/baselines/).
name: ivrl_coward
learner: ivdac
mixer: qmix
needs: fixed
character: coward
reward_scale: 0.2
