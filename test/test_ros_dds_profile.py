"""The project's Fast DDS profile reaches every node process, and a user's own profile wins."""

from pathlib import Path

from ivrl_ros.nodes import procs
from ivrl_ros.nodes.dds_profile import PROFILES_FILE, use_project_profile


def test_node_environments_use_the_project_profile_unless_told_otherwise():
    env = procs.ros_env(7, base={})
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(PROFILES_FILE)
    assert env["RMW_FASTRTPS_USE_QOS_FROM_XML"] == "1"
    assert env["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"  # no shared memory: dds_profile.py
    assert (
        procs.ros_env(7, base={"FASTDDS_BUILTIN_TRANSPORTS": "DEFAULT"})[
            "FASTDDS_BUILTIN_TRANSPORTS"
        ]
        == "DEFAULT"
    )
    text = Path(PROFILES_FILE).read_text()
    weights_reader = text.split('<data_reader profile_name="/trainer/weights">', 1)[1]
    assert weights_reader.split("</data_reader>")[0].strip() == (
        "<historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>"
    )  # the topic with large samples
    mine = use_project_profile({"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/my_profile.xml"})
    assert mine == {"FASTRTPS_DEFAULT_PROFILES_FILE": "/etc/my_profile.xml"}
    assert use_project_profile({"IVRL_DDS_PROFILE": "off"}) == {"IVRL_DDS_PROFILE": "off"}
