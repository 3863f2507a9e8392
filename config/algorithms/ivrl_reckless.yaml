# Fixed-character IVRL (reckless): the needs weights fixed to the reckless preset of config/needs.yaml,
# the innate reward scaled as the default's (why: studies/baselines/).
name: ivrl_reckless
learner: ivdac
mixer: qmix
needs: fixed
character: reckless
reward_scale: 0.2
