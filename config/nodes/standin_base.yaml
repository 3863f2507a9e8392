# standin_base parameters (python -m ivrl_ros.nodes.standin_base --ros-args
#   --params-file config/nodes/standin_base.yaml): the stand-in robot bases of the tests.
# The values are the node's PARAMS defaults (the one source; test_ros_bridge checks): edit a copy.
/**:
  ros__parameters:
    scenario: cooperative_mission   # scenario of the team (kinds, speeds, radii, map)
    robots: ""                      # robots to run, space-separated (empty: the scenario's whole team)
    rate: 20.0                      # odometry messages per second (wall clock)
    time_scale: 1.0                 # robot seconds per wall-clock second
    latency: 0.0                    # seconds from a command to its effect
    cmd_timeout: 1.0                # seconds without a command after which a base stops
    pos_noise: 0.0                  # std of the odometry position noise, m
    heading_noise: 0.0              # std of the odometry heading noise, rad
    max_accel: 4.0                  # acceleration limit, m/s^2
    max_turn_rate: 3.0              # UGV turn-rate limit, rad/s
    uav_tau: 0.25                   # UAV velocity time constant, s
    seed: 0                         # seed of the odometry noise
