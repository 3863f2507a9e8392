# QMIX (Rashid et al. 2018): epsilon-greedy agents on Q_i, a monotonic mixer of the state.
# why: PyMARL's qmix.yaml settings, studies/baselines/
name: qmix
learner: q
mixer: qmix
epsilon_start: 1.0
epsilon_finish: 0.05
epsilon_anneal_steps: 50000
replay_episodes: 5000
replay_batch: 32
target_update_episodes: 200
double_q: true
target: nstep
n_step: 1
