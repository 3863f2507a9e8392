"""ivrl_replay: republish a recorded bag (``ivrl_record``, or ``ros2 bag record -s mcap``) with its
timing, like ``ros2 bag play``.

    ivrl_replay runs/x/bag [--rate 1.0] [--topics REGEX] [--exclude REGEX] [--wait-subscribers 0]

One publisher per recorded topic, with the QoS its recorded publishers offered (so latched topics
stay latched; reliable volatile topics keep all history, so a slow reader loses nothing and the
replay waits for it instead); messages go out as their recorded CDR bytes, spaced by their recorded
receive times divided by ``--rate`` (0: as fast as possible). ``--wait-subscribers N`` holds the first
message until every topic has N readers (feeding tests or a viewer that starts late); ``--topics``
/ ``--exclude`` pick the topics (``--exclude '^/clock$'`` leaves out the sim clock, say).
Prints the number of messages published per topic at the end.
"""

from __future__ import annotations

import argparse
import struct
import sys
import time
from collections import Counter
from pathlib import Path

from ivrl_ros.nodes import qos
from ivrl_ros.nodes.bag import BagError, read_messages, read_topics
from ivrl_ros.nodes.cli import HelpFormatter, doc_help, fail, running, split_ros_args
from ivrl_ros.nodes.recorder import message_class, topic_filters


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="ivrl_replay",
        formatter_class=HelpFormatter,
        **doc_help(__doc__),
    )
    ap.add_argument("bag", help="bag folder (BAG/ with BAG_0.mcap) or .mcap file")
    ap.add_argument(
        "--rate",
        type=float,
        default=1.0,
        help="playback speed factor (2: twice as fast; 0: no waiting)",
    )
    ap.add_argument("--topics", default=".", help="replay topics matching this regex")
    ap.add_argument("--exclude", default=r"^$", help="but not those matching this regex")
    ap.add_argument(
        "--wait-subscribers",
        type=int,
        default=0,
        help="before the first message, wait until every topic has this many readers",
    )
    ap.add_argument(
        "--wait-timeout",
        type=float,
        default=60.0,
        help="give up waiting for readers after this many seconds (exit 1)",
    )
    return ap


def check_bag(bag: Path) -> None:
    """A readable bag (folder or .mcap file), else one line and exit 2 (before ROS starts)."""
    from mcap.exceptions import McapError

    if bag.is_file() and bag.suffix != ".mcap":
        fail("ivrl_replay", f"{bag}: not an MCAP bag (give the bag folder or its .mcap file)")
    try:
        read_topics(bag)
    except (BagError, OSError) as e:
        fail("ivrl_replay", str(e))
    except (McapError, struct.error, EOFError, ValueError) as e:  # a damaged or foreign file
        why = f"{type(e).__name__}: {e}" if str(e) else f"{type(e).__name__}, cut short?"
        fail("ivrl_replay", f"{bag}: not a readable MCAP bag ({why})")


def replay_qos(offered: list[dict]):
    """The recorded publishers' QoS (``qos.from_bag_dicts``), but reliable volatile topics keep
    all history: a slow reader then slows the replay down instead of losing messages (a
    keep-last writer overwrites what a reader has not acknowledged yet)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    profile = qos.from_bag_dicts(offered)
    if (
        profile.reliability == ReliabilityPolicy.RELIABLE
        and profile.durability == DurabilityPolicy.VOLATILE
    ):
        profile.history = HistoryPolicy.KEEP_ALL
    return profile


class Replayer:
    """Publishers for a bag's topics, and the timed loop that republishes its messages."""

    def __init__(self, a: argparse.Namespace, node):
        self.a, self.node = a, node
        include, exclude = topic_filters(a.topics, a.exclude, "ivrl_replay")
        self.topics = {
            t: info
            for t, info in read_topics(Path(a.bag)).items()
            if include.search(t) and not exclude.search(t)
        }
        self.pubs = {
            t: node.create_publisher(message_class(info.type), t, replay_qos(info.qos))
            for t, info in self.topics.items()
        }
        self.sent: Counter = Counter()

    def wait_for_readers(self, executor) -> bool:
        """Spin until every publisher has ``--wait-subscribers`` readers (or the timeout)."""
        n, end = self.a.wait_subscribers, time.monotonic() + self.a.wait_timeout
        while n > 0 and running():
            if all(p.get_subscription_count() >= n for p in self.pubs.values()):
                return True
            if time.monotonic() > end:
                short = sorted(t for t, p in self.pubs.items() if p.get_subscription_count() < n)
                print(
                    f"ivrl_replay: fewer than {n} readers on {short} after "
                    f"{self.a.wait_timeout:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
                return False
            executor.spin_once(timeout_sec=0.05)
        return True

    def play(self, executor) -> None:
        """Publish every message at its recorded offset / rate (spinning in between)."""
        t0_wall, t0_bag = time.monotonic(), None
        for m in read_messages(Path(self.a.bag)):
            if m.topic not in self.pubs:
                continue
            if not running():
                return
            t0_bag = m.stamp_ns if t0_bag is None else t0_bag
            if self.a.rate > 0:
                due = t0_wall + (m.stamp_ns - t0_bag) / 1e9 / self.a.rate
                while (left := due - time.monotonic()) > 0 and running():
                    executor.spin_once(timeout_sec=min(left, 0.05))
            self.pubs[m.topic].publish(m.data)
            self.sent[m.topic] += 1


def main(argv=None) -> int:
    """``ivrl_replay`` executable."""
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from ivrl_ros.nodes.cli import install_stop_signals, make_executor
    from ivrl_ros.nodes.dds_profile import use_project_profile

    own, ros_args = split_ros_args(sys.argv[1:] if argv is None else list(argv))
    a = build_parser().parse_args(own)
    if a.rate < 0:
        fail("ivrl_replay", f"--rate must be >= 0 (0: no waiting), got {a.rate}")
    topic_filters(a.topics, a.exclude, "ivrl_replay")  # before ROS starts
    check_bag(Path(a.bag))
    use_project_profile()
    rclpy.init(args=["ivrl_replay"] + ros_args, signal_handler_options=SignalHandlerOptions.NO)
    install_stop_signals()
    node = Node("ivrl_replay")
    try:
        try:
            rp = Replayer(a, node)
        except (BagError, ImportError, AttributeError, OSError) as e:
            print(f"ivrl_replay: {e}", file=sys.stderr)
            return 2
        executor = make_executor()
        executor.add_node(node)
        if not rp.wait_for_readers(executor):
            return 1
        rp.play(executor)
        # reliable readers get the last messages before the writers go away
        from rclpy.duration import Duration

        for pub in rp.pubs.values():
            pub.wait_for_all_acked(Duration(seconds=5))
        total = sum(rp.sent.values())
        print(f"ivrl_replay: published {total} messages on {len(rp.sent)} topics", flush=True)
        for t in sorted(rp.sent):
            print(f"  {t}: {rp.sent[t]}", flush=True)
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
