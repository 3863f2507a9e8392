"""The project's Fast DDS profile (``config/dds/fastdds_profiles.xml``): every node process and
every process that ``procs`` starts uses it, however it was launched.

Fast DDS reads the two variables when the first participant is created, so
:func:`use_project_profile` runs before ``rclpy.init``. A profiles file the user already named in
``FASTRTPS_DEFAULT_PROFILES_FILE`` wins (and then ``RMW_FASTRTPS_USE_QOS_FROM_XML`` is the
user's to set too); ``IVRL_DDS_PROFILE=off`` leaves rmw_fastrtps's defaults (for comparisons).

The profile also makes UDP the only transport (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` unless set):
over Fast DDS's shared memory, a node restarted after a crash (SIGKILL, OOM) can match its peers
and still never receive from them (https://github.com/eProsima/Fast-DDS/issues/5053); a killed
central_trainer resumed deaf to the arena. ``FASTDDS_BUILTIN_TRANSPORTS=DEFAULT`` brings it back.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

from sim.paths import CONFIG_DIR

PROFILES_FILE = CONFIG_DIR / "dds" / "fastdds_profiles.xml"


def use_project_profile(env: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    """Point ``env`` (default: this process's environment) at the project profile unless it
    names one already; -> ``env``."""
    env = os.environ if env is None else env
    if env.get("IVRL_DDS_PROFILE", "on") == "off":
        return env
    if not env.get("FASTRTPS_DEFAULT_PROFILES_FILE"):
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(PROFILES_FILE)
        env["RMW_FASTRTPS_USE_QOS_FROM_XML"] = "1"
        env.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
    return env
