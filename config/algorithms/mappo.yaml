# MAPPO (Yu et al. 2022): clipped PPO with a centralised value V(s) (a GRU over the episode's
# states) and normalised value targets. The paper's SMAC settings: Adam lr 5e-4, 5 epochs over
# one minibatch, clip 0.2, GAE lambda 0.95, entropy 0.01, Huber value loss (delta 10).
name: mappo
learner: mappo
needs: none
optimizer: adam
lr: 0.0005
ppo_epochs: 5
ppo_clip: 0.2
value_norm: true
target: td_lambda
td_lambda: 0.95
entropy_coef: 0.01
