# QMIX (Rashid et al. 2018): epsilon-greedy agents on Q_i, a monotonic mixer over the state.
# Settings of PyMARL's qmix.yaml (the SMAC reference): epsilon 1 -> 0.05 over 50k env steps,
# a 5000-episode replay buffer, 32 episodes per update, target networks every 200 episodes,
# double-Q 1-step targets, RMSprop lr 5e-4, mixer embed 32, hypernetwork embed 64.
name: qmix
learner: q
mixer: qmix
needs: none
action_selection: epsilon_greedy
epsilon_start: 1.0
epsilon_finish: 0.05
epsilon_anneal_steps: 50000
replay_episodes: 5000
replay_batch: 32
target_update_episodes: 200
double_q: true
target: nstep
n_step: 1
