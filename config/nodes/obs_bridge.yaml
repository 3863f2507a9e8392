# obs_bridge parameters (python -m ivrl_ros.nodes.obs_bridge --ros-args
#   --params-file config/nodes/obs_bridge.yaml). The obstacle map of a real site goes in `obstacles`.
# The values are the node's PARAMS defaults (the one source; test_ros_bridge checks): edit a copy.
/**:
  ros__parameters:
    scenario: cooperative_mission   # mission scenario whose observations to build
    robots: ""                      # robots whose obs to publish, space-separated (empty: every robot)
    step_seconds: 0.0               # robot time per step (0: the scenario's step)
    time_scale: 1.0                 # robot seconds per wall-clock second (stand-in tests run faster)
    max_age: 1.0                    # wall-clock seconds after which an input is stale
    max_future: 0.5                 # wall-clock seconds a stamp may be ahead of this node's clock
    obstacles: scenario             # obstacle map: 'scenario' (its config), 'world' (obstacle markers on /world/entities), 'none', or boxes 'xmin ymin xmax ymax; ...' (m)
