# IA2C (the paper's IAL): independent actor-critics, each critic V_i(o_i) on its own obs.
# why: VDAC's optimiser and targets, so that only the critic differs: studies/baselines/
name: ia2c
learner: ia2c
