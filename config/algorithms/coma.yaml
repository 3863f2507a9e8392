# COMA (Foerster et al. 2018): a centralised critic Q(s, a), the counterfactual baseline.
# why: PyMARL's coma.yaml settings, studies/baselines/
name: coma
learner: coma
target: td_lambda
td_lambda: 0.8
target_update_episodes: 200
critic_hidden: 128
