# IA2C (the paper's IAL): independent actor-critics, each critic V_i(o_i) on its own observation;
# the VDAC optimiser and targets, so only the critic differs (studies/baselines/).
name: ia2c
learner: ia2c
needs: none
