"""The project's Fast DDS profile reaches every node process, and a user's own profile wins."""
from pathlib import Path

from ivrl_ros.nodes import procs
from ivrl_ros.nodes.dds_profile import PROFILES_FILE, use_project_profile


def test_node_environments_use_the_project_profile_unless_told_otherwise():
    env = procs.ros_env(7, base={})
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(PROFILES_FILE)
    assert env["RMW_FASTRTPS_USE_QOS_FROM_XML"] == "1"
    assert "<historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>" in Path(PROFILES_FILE).read_text()
    mine = use_project_profile({"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/my_profile.xml"})
    assert mine == {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/my_profile.xml"}
    assert use_project_profile({"IVRL_DDS_PROFILE": "off"}) == {"IVRL_DDS_PROFILE": "off"}
