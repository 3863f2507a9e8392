# Fast-path training run (ivrl_ros.learning.config.TrainConfig). Algorithm fields come from
# config/algorithms/<algorithm>.yaml; the 'algo:' block below overrides single fields.
algorithm: ivdac_mix
scenario: homogeneous_long_range
seed: 0
batch_episodes: 8
vec_mode: inproc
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
