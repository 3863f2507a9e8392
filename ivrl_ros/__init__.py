"""ivrl_ros: innate-values-driven cooperative multi-robot RL on ROS 2 (IVDAC-mix / IVDAC-sum)."""

__version__ = "0.1.0"
