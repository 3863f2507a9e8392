# The fast setting (issue 11): train.yaml with the arenas as one batched sim.VecEnv (the same
# episodes as inproc, stepped together), 32 episodes collected at once and learned from in 4
# updates of 8 (the default's updates per env step), the 2nd-4th corrected by V-trace for the
# policy that acted, and the frame-stacking feed-forward networks of ivdac_mix_fast.
#   ivrl_train --config config/train_fast.yaml --scenario heterogeneous_melee
algorithm: ivdac_mix_fast
scenario: homogeneous_long_range
seed: 0
batch_episodes: 32
minibatch_episodes: 8
minibatch_vtrace: true
vec_mode: batched
total_env_steps: 500000
eval_every: 25000
eval_episodes: 32
checkpoint_every: 50000
log_every: 5000
runs_dir: runs
torch_threads: 1
tensorboard: true
progress: true
algo: {}
