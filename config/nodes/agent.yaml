# agent_node parameters (python -m ivrl_ros.nodes.agent_node --ros-args -r __ns:=/ugv_0
#   --params-file config/nodes/agent.yaml). "/**" applies to every robot namespace.
# The values are agent_node.PARAMS' defaults (the one source; test_ros_cli checks): edit a copy.
/**:
  ros__parameters:
    agent_index: -1            # -1: from the namespace (/ugv_0 -> index of 'ugv_0' in the env)
    backend: torch             # torch | onnx (ONNX Runtime, no torch; policy from /trainer/policy_onnx)
    checkpoint: ""             # .pt (torch) / .onnx (onnx); empty: act once the trainer's weights arrive
    greedy: false              # argmax actions / mean needs weights
    mode: lockstep             # lockstep | free (must match the arena)
    max_speed: 1.0             # cmd_vel speed of a move action (m/s)
    seed: -1                   # action sampler seed (-1: unseeded)
    accept_older_weights: false
    autostart: true            # configure + activate at start (false: wait for <node>/change_state)
    obs_timeout: 1.0           # free mode: watchdog stops the robot after this many s without obs (0: off)
    weights_key_file: ""       # shared key: only signed weights/specs (empty: $IVRL_WEIGHTS_KEY_FILE)
