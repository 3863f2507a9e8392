# arena_node parameters (python -m ivrl_ros.nodes.arena_node --ros-args --params-file config/nodes/arena.yaml)
# The values are arena_node.PARAMS' defaults (the one source; test_ros_cli checks): edit a copy.
/**:
  ros__parameters:
    scenario: heterogeneous_melee
    seed: 0                    # episode e is reset with sim.episode_seed(seed, e)
    mode: lockstep             # lockstep (training) | free (fixed control rate)
    step_timeout: 0.5          # lockstep: seconds to wait for every live robot's action
    first_step_timeout: 5.0    # lockstep: timeout of the very first step (agents warming up)
    resend_after: 0.1          # lockstep: re-send an unanswered observation after this many s (0: never)
    control_rate: 10.0         # free: steps per second
    max_action_age: 2          # free: steps an older action stays usable
    episodes: 0                # 0: run until shut down
    wait_for_agents: 30.0      # seconds to wait for every robot's agent before the first episode
    wait_for_trainer: false    # also wait for a trainer on /arena/step
    wait_for_recorder: false   # also wait for ivrl_record's /recorder/ready (team --record)
    step_seconds: 0.0          # sim seconds per step for /clock (0: the env's dt)
    viz_every: 1               # odom + markers every N steps (0: never)
    first_episode: 0
    exclusive_action_publisher: false  # refuse a robot's actions while 2+ nodes publish them
    weights_key_file: ""       # sign episode events and arena info with this key (team: its run key)
