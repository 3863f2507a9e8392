# Fixed-character IVRL (neutral): the needs weights fixed to the neutral preset of config/needs.yaml,
# the innate reward scaled as the default's (why: studies/baselines/).
name: ivrl_neutral
learner: ivdac
mixer: qmix
needs: fixed
character: neutral
reward_scale: 0.2
