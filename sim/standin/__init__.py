"""Stand-ins for real robots (no ROS, no torch, no pymunk): motion models that are not the arena's
physics (``motion``) and a referee that scores a mission from the robots' poses (``referee``).

They exist so that the path from ``cmd_vel`` to ``odom`` to an observation can be run and
measured without a robot, with a motion model, latency and noise that differ from training.
"""
