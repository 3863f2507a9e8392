# COMA (Foerster et al. 2018): centralised critic Q(s, a) with the counterfactual baseline.
# Settings after PyMARL's coma.yaml: TD(lambda 0.8) critic targets, target critic refreshed every
# 200 episodes, a 128-wide 3-layer critic, lr 5e-4 RMSprop (the project's actor-critic defaults).
name: coma
learner: coma
needs: none
target: td_lambda
td_lambda: 0.8
target_update_episodes: 200
critic_hidden: 128
