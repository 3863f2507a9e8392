"""Where the YAML configuration lives, in a source tree and in an install (one resolver for all).

Order: ``$IVRL_ROS_CONFIG`` if set; the source tree's ``config/`` (``<repo>/config`` beside
``sim/``); the ament install's ``<prefix>/share/ivrl_ros/config`` (this file then lives in
``<prefix>/lib/pythonX.Y/site-packages/sim/``).
"""

from __future__ import annotations

import os
from pathlib import Path


def config_dir() -> Path:
    """The directory holding scenarios/, algorithms/, nodes/, needs.yaml and train.yaml."""
    env = os.environ.get("IVRL_ROS_CONFIG")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    source = here.parents[1] / "config"
    if source.is_dir():
        return source
    return here.parents[4] / "share" / "ivrl_ros" / "config"


CONFIG_DIR = config_dir()
