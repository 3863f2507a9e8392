# MAPPO (Yu et al. 2022): clipped PPO with a centralised value V(s), normalised targets.
# why: the paper's SMAC settings, studies/baselines/
name: mappo
learner: mappo
optimizer: adam
lr: 0.0005
ppo_epochs: 5
ppo_clip: 0.2
value_norm: true
target: td_lambda
td_lambda: 0.95
entropy_coef: 0.01
