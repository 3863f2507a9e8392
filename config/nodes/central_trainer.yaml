# central_trainer parameters (python -m ivrl_ros.nodes.central_trainer --ros-args
#   --params-file config/nodes/central_trainer.yaml)
# The values are central_trainer.PARAMS' defaults (the one source; test_ros_cli checks): edit a copy.
/**:
  ros__parameters:
    scenario: heterogeneous_melee
    algorithm: ivdac_mix       # ivdac_mix | ivdac_sum | vdac_mix | vdac_sum | ivrl_neutral ... (config/algorithms)
    algo_overrides: ""         # fresh / warm-start weights: algorithm fields, e.g. "lr=0.001 entropy_coef=0.02"
    arenas: ""                 # several arenas: their worlds, e.g. "/arena_0 /arena_1" (team --arenas N)
    batch_episodes: 8
    max_policy_lag: 4          # V-trace corrects episodes acted by up to 4 versions old
    checkpoint_path: runs/ros/checkpoint.pt
    checkpoint_every: 1
    resume: false
    init_checkpoint: ""        # warm start from a fast-trainer checkpoint
    seed: 0
    mode: lockstep
    grace_seconds: 3.0
    max_updates: 0
    episode_dump_dir: ""
    torch_threads: 1
    weights_key_file: ""       # shared key: sign weights/spec (empty: $IVRL_WEIGHTS_KEY_FILE)
