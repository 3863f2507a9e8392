# standin_referee parameters (python -m ivrl_ros.nodes.standin_referee --ros-args
#   --params-file config/nodes/standin_referee.yaml): scores stand-in mission episodes.
# The values are the node's PARAMS defaults (the one source; test_ros_bridge checks): edit a copy.
/**:
  ros__parameters:
    scenario: cooperative_mission   # mission scenario to referee
    seed: 0                         # run seed: episode e is drawn with sim.episode_seed(seed, e)
    episodes: 0                     # stop after this many episodes (0 = run until shut down)
    first_episode: 0                # number of the first episode
    step_seconds: 0.0               # robot time per scored step (0: the scenario's step)
    time_scale: 1.0                 # robot seconds per wall-clock second
    wait_for_robots: 30.0           # wall seconds to wait before the first episode for every robot's odometry, a bridge and an agent on its obs, and every reader of /arena/episode
    episode_readers: 0              # also wait for this many matched readers of /arena/episode (bridge, agents, a monitor)
    place_timeout: 5.0              # wall seconds to wait for the bases at an episode's start pose
    place_tolerance: 0.3            # m: a base is at its start pose within this distance
    publish_obstacles: false        # also publish the obstacle boxes on /world/entities
