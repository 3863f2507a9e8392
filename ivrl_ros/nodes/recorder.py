"""ivrl_record: record the team's topics to a rosbag2 (Jazzy) MCAP bag (``bag``), like ``ros2 bag
record -a -s mcap`` (not available from PyPI).

    ivrl_record -o runs/x/bag [--scenario heterogeneous_melee] [--topics REGEX] [--exclude REGEX]

Every topic in the graph that matches ``--topics`` and not ``--exclude`` is subscribed once a
publisher offers it (discovery is polled every 0.2 s), with the QoS rosbag2 would pick (reliable /
transient_local only if every publisher offers it); messages are written as the serialized CDR
bytes DDS delivered (``raw``), stamped with their receive time. With ``--scenario`` the team's
topics (docs/topics.md) are subscribed from the start with the contract's QoS (``team --record``
passes it), and once every one of them has matched its publisher the recorder latches
``/recorder/ready``: an arena started with ``wait_for_recorder:=true`` holds its first episode
until then, so a slow discovery (seconds on a loaded machine) does not cost the start of the run.
``--ready-without REGEX`` names team topics not to wait for (``team --no-trainer``: the trainer's).
SIGINT / SIGTERM close the bag (MCAP summary and ``metadata.yaml``).
"""

from __future__ import annotations

import argparse
import functools
import importlib
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.bag import BagError, BagWriter
from ivrl_ros.nodes.cli import HelpFormatter, doc_help, fail, run_node, split_ros_args

#: node chatter, not team data: logs (in the run's log files), parameter and lifecycle events and
#: node health (``--exclude ''`` records them too)
DEFAULT_EXCLUDE = r"^/(rosout|parameter_events|diagnostics)$|/transition_event$"
F32, I32, U8, STRING = (
    "std_msgs/msg/Float32MultiArray",
    "std_msgs/msg/Int32MultiArray",
    "std_msgs/msg/UInt8MultiArray",
    "std_msgs/msg/String",
)


def team_topics(
    robots: list[str], mode: str, worlds: Sequence[str] = ("",)
) -> list[tuple[str, str, object]]:
    """(topic, type, QoS its publisher offers) of every topic a team publishes (with several
    arenas: every world's arena and robot topics, the trainer's once)."""
    step = qos.step_qos(mode)
    out = []
    for w in worlds:
        for r in robots:
            t = functools.partial(tc.robot_topic, r, world=w)
            out += [
                (t(tc.OBS), F32, step),
                (t(tc.ACTION), I32, step),
                (t(tc.NEEDS), F32, step),
                (t(tc.UTILITY), F32, step),
                (t(tc.CMD_VEL), "geometry_msgs/msg/Twist", qos.VIZ_QOS),
                (t(tc.ODOM), "nav_msgs/msg/Odometry", qos.VIZ_QOS),
            ]
        at = functools.partial(tc.world_topic, w)
        out += [
            (at(tc.ARENA_INFO), STRING, qos.LATCHED_QOS),
            (at(tc.ARENA_STATE), F32, step),
            (at(tc.ARENA_STEP), F32, step),
            (at(tc.ARENA_EPISODE), STRING, qos.EVENTS_QOS),
            (at(tc.ARENA_MARKERS), "visualization_msgs/msg/MarkerArray", qos.VIZ_QOS),
            (at(tc.CLOCK), "rosgraph_msgs/msg/Clock", qos.VIZ_QOS),
        ]
    return out + [
        (tc.TRAINER_WEIGHTS, U8, qos.LATCHED_QOS),
        (tc.TRAINER_ACTOR_SPEC, STRING, qos.LATCHED_QOS),
        (tc.TRAINER_POLICY_ONNX, U8, qos.LATCHED_QOS),
        (tc.TRAINER_METRICS, STRING, qos.EVENTS_QOS),
    ]


def topic_regex(pattern: str, prog: str) -> re.Pattern:
    """A topic regular expression compiled; a bad one is a clear error."""
    try:
        return re.compile(pattern)
    except re.error as e:
        fail(prog, f"bad topic regular expression {e.pattern!r}: {e}")


def topic_filters(include: str, exclude: str, prog: str) -> tuple[re.Pattern, re.Pattern]:
    """``--topics`` / ``--exclude`` compiled."""
    return topic_regex(include, prog), topic_regex(exclude, prog)


def reader_qos(offered: list[dict]):
    """What the recorder reads a topic with: what its publishers offer (rosbag2's rule), deep
    (1000; 100 for latched topics, whose writers keep 1) so a busy moment loses nothing."""
    return qos.from_bag_dicts(offered, depth=1000, latched_depth=100)


def message_class(type_name: str):
    """``pkg/msg/Type`` -> the generated Python message class."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class Recorder:
    """Subscribes (raw) to the matching topics and writes what arrives to a :class:`BagWriter`."""

    def __init__(self, a: argparse.Namespace):
        from rclpy.node import Node

        self.node = node = Node("ivrl_record")
        self.log = node.get_logger()
        self.include, self.exclude = topic_filters(a.topics, a.exclude, "ivrl_record")
        try:
            self.bag = BagWriter(Path(a.output))
        except (BagError, OSError) as e:
            fail("ivrl_record", str(e))
        self.subs: dict[str, object] = {}
        self.skipped: set[str] = {tc.RECORDER_READY}  # its own signal is not a team topic
        self.awaited: list[str] = []  # team topics whose publisher must match before "ready"
        self.ready_pub = None
        if a.scenario:
            import sim

            env = sim.make_env(a.scenario, seed=0)
            robots = list(env.get_env_info()["agent_names"])
            env.close()
            try:
                worlds = tc.parse_worlds(a.worlds)
            except ValueError as e:
                fail("ivrl_record", f"--worlds: {e}")
            ready_without = topic_regex(a.ready_without, "ivrl_record") if a.ready_without else None
            for topic, type_name, profile in team_topics(robots, a.mode, worlds):
                if self.wanted(topic):  # a deep reader of what the publisher offers
                    offered = [qos.to_bag_dict(profile)]
                    self.subscribe(topic, type_name, reader_qos(offered), offered)
                    if topic in self.subs and not (ready_without and ready_without.search(topic)):
                        self.awaited.append(topic)
            from std_msgs.msg import String

            self.ready_pub = node.create_publisher(String, tc.RECORDER_READY, qos.LATCHED_QOS)
            self.ready_timer = node.create_timer(0.05, self.announce_when_matched)
        self.timer = node.create_timer(0.2, self.discover)
        self.discover()
        self.log.info(f"ivrl_record: recording to {self.bag.folder / self.bag.file_name}")

    def wanted(self, topic: str) -> bool:
        return bool(self.include.search(topic)) and not self.exclude.search(topic)

    def discover(self) -> None:
        """Subscribe to every new matching topic that has a publisher."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.subs or topic in self.skipped or not self.wanted(topic):
                continue
            if len(types) != 1:
                self.skipped.add(topic)
                self.log.warn(f"ivrl_record: not recording {topic}: several types {types}")
                continue
            offered = [
                qos.to_bag_dict(i.qos_profile)
                for i in self.node.get_publishers_info_by_topic(topic)
            ]
            if offered:
                self.subscribe(topic, types[0], reader_qos(offered), offered)

    def announce_when_matched(self) -> None:
        """Latch ``/recorder/ready`` once every awaited team topic has matched a publisher
        (checked from the reader's side: ``get_publisher_count`` counts matched writers)."""
        waiting = [t for t in self.awaited if self.subs[t].get_publisher_count() == 0]
        if waiting:
            return
        self.ready_timer.cancel()
        # logged first, so whoever gets the message finds the line in the log
        self.log.info(
            f"ivrl_record: every awaited team topic ({len(self.awaited)}) has matched "
            f"its publisher; latching {tc.RECORDER_READY}"
        )
        self.ready_pub.publish(
            tc.encode_recorder_ready(self.node.get_fully_qualified_name(), self.awaited)
        )

    def subscribe(self, topic: str, type_name: str, profile, offered: list[dict]) -> None:
        try:
            msg_type = message_class(type_name)
            self.bag.add_topic(topic, type_name, offered)
        except (BagError, ImportError, AttributeError, ValueError) as e:
            self.skipped.add(topic)
            self.log.error(f"ivrl_record: not recording {topic} ({type_name}): {e}")
            return
        write = self.bag.write
        self.subs[topic] = self.node.create_subscription(
            msg_type, topic, lambda data, t=topic: write(t, data, time.time_ns()), profile, raw=True
        )

    def close(self) -> None:
        """Finish the bag (called by the spin loop's shutdown)."""
        self.bag.close()
        n = sum(t.count for t in self.bag.topics.values())
        print(
            f"ivrl_record: {n} messages on {len(self.bag.topics)} topics in {self.bag.folder}",
            flush=True,
        )

    def destroy_node(self) -> None:
        self.node.destroy_node()


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="ivrl_record",
        formatter_class=HelpFormatter,
        **doc_help(__doc__),
    )
    ap.add_argument("-o", "--output", required=True, help="bag folder to create (BAG/BAG_0.mcap)")
    ap.add_argument("--topics", default=".", help="record topics matching this regex (.: all)")
    ap.add_argument("--exclude", default=DEFAULT_EXCLUDE, help="but not those matching this regex")
    ap.add_argument(
        "--scenario",
        default="",
        help="subscribe to this scenario's team topics from the start (docs/topics.md)",
    )
    ap.add_argument(
        "--mode",
        default="lockstep",
        choices=tc.MODES,
        help="the team's per-step QoS (with --scenario)",
    )
    ap.add_argument(
        "--worlds",
        default="",
        help="with --scenario: the arenas' worlds, "
        "space-separated ('/arena_0 /arena_1'; "
        "default: the one arena at the root)",
    )
    ap.add_argument(
        "--ready-without",
        default="",
        help="with --scenario: team topics (a regex) "
        "not to wait for before latching "
        f"{tc.RECORDER_READY}",
    )
    return ap


def main(argv=None) -> int:
    """``ivrl_record`` executable."""
    own, ros_args = split_ros_args(sys.argv[1:] if argv is None else list(argv))
    a = build_parser().parse_args(own)
    check_args(a)
    return run_node(lambda: Recorder(a), ros_args)


def check_args(a: argparse.Namespace) -> None:
    """Command-line errors before ROS starts: one line each, exit 2."""
    topic_filters(a.topics, a.exclude, "ivrl_record")
    if a.ready_without:
        topic_regex(a.ready_without, "ivrl_record")
    if a.scenario:
        import sim
        from sim.config import did_you_mean

        if a.scenario not in sim.SCENARIOS:
            fail(
                "ivrl_record",
                f"--scenario {a.scenario!r} is not one of {list(sim.SCENARIOS)}"
                + did_you_mean(a.scenario, sim.SCENARIOS),
            )
        try:
            tc.parse_worlds(a.worlds)
        except ValueError as e:
            fail("ivrl_record", f"--worlds: {e}")
    out = Path(a.output)
    if out.exists() and not out.is_dir():
        fail("ivrl_record", f"--output {out}: a file; the bag is a folder (BAG/BAG_0.mcap)")
    if (out / "metadata.yaml").exists() or list(out.glob("*.mcap")):
        fail("ivrl_record", f"--output {out} already holds a bag (pick another --output)")


if __name__ == "__main__":
    raise SystemExit(main())
