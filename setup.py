"""ament_python package definition for ivrl_ros (installed colcon-style by scripts/setup.sh)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ivrl_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["ivrl_ros", "ivrl_ros.*", "sim", "sim.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/algorithms", glob("config/algorithms/*.yaml")),
        (f"share/{PACKAGE}/config/nodes", glob("config/nodes/*.yaml")),
        (f"share/{PACKAGE}/config/dds", glob("config/dds/*.xml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="ivrl_ros maintainers",
    description="Innate-values-driven cooperative multi-robot RL (IVDAC-mix) on ROS 2",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "agent_node = ivrl_ros.nodes.agent_node:main",
            "arena_node = ivrl_ros.nodes.arena_node:main",
            "central_trainer = ivrl_ros.nodes.central_trainer:main",
            "team = ivrl_ros.nodes.team:main",
            "ivrl_train = ivrl_ros.learning.train:main",
            "ivrl_sweep = ivrl_ros.learning.sweep:main",
            "ivrl_report = ivrl_ros.learning.results_report:main",
            "ivrl_export = ivrl_ros.learning.deploy.onnx_export:main",
            "ivrl_eval = ivrl_ros.learning.evaluate:main",
            "ivrl_record = ivrl_ros.nodes.recorder:main",
            "ivrl_replay = ivrl_ros.nodes.replay:main",
            "ivrl_arena_demo = sim.demo:main",
            "obs_bridge = ivrl_ros.nodes.obs_bridge:main",
            "standin_base = ivrl_ros.nodes.standin_base:main",
            "standin_referee = ivrl_ros.nodes.standin_referee:main",
        ],
    },
)
