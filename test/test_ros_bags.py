"""Bags: ``team --backend onnx --record`` learns with ONNX agents and writes a rosbag2 MCAP bag that
the independent ``rosbags`` library reads back (topics, types, counts, one decoded message of each
type); ``ivrl_replay`` republishes it into a fresh, arena-free graph with the same counts."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

import sim
from ivrl_ros.nodes import bag, procs, qos
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes.probe import Probe
from ivrl_ros.nodes.recorder import message_class, team_topics

pytestmark = pytest.mark.timeout(420)
SCENARIO = "heterogeneous_melee"
REPO = Path(__file__).resolve().parents[1]
ROBOTS = list(sim.make_env(SCENARIO).get_env_info()["agent_names"])


def _env(domain: int) -> dict:
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A short learning run of the main job with ONNX agents, recorded."""
    run = tmp_path_factory.mktemp("bags") / "run"
    domain = procs.unique_domain_id(os.getpid() + 71)
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "ivrl_ros.nodes.team",
            "--scenario",
            SCENARIO,
            "--backend",
            "onnx",
            "--record",
            "--episodes",
            "6",
            "--batch-episodes",
            "2",
            "--step-timeout",
            "0.5",
            "--duration",
            "240",
            "--run-dir",
            str(run),
            "--domain-id",
            str(domain),
            "--no-gif",
        ],
        env=_env(domain),
        cwd=str(REPO),
        capture_output=True,
        text=True,
        timeout=360,
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return run


@pytest.mark.slow
def test_rosbags_reads_the_recording_topics_types_counts_and_messages(recorded):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    expected = {t: type_name for t, type_name, _ in team_topics(ROBOTS, "lockstep")}
    counts: Counter = Counter()
    first: dict[str, object] = {}  # type -> its first message
    on_topic: dict[str, object] = {}  # topic -> its first message
    versions = set()
    events = []  # /arena/episode, in order
    steps: dict[str, set] = {}  # per-step topic of the arena -> its (episode, step) keys
    per_step = ["/arena/step", *(f"/{r}/utility" for r in ROBOTS)]
    with Reader(recorded / "bag") as reader:
        topics = {c.topic: c for c in reader.connections}
        assert {t: c.msgtype for t, c in topics.items()} == expected
        for conn in reader.connections:  # each schema parses on its own (independent parser)
            assert conn.msgtype in get_types_from_msg(conn.msgdef.data, conn.msgtype)
        for conn, _, raw in reader.messages():
            counts[conn.topic] += 1
            msg = typestore.deserialize_cdr(raw, conn.msgtype)
            first.setdefault(conn.msgtype, msg)
            on_topic.setdefault(conn.topic, msg)
            if conn.topic == "/ugv_0/action":
                versions.add(int(msg.data[3]))
            elif conn.topic == "/arena/episode":
                events.append(json.loads(msg.data))
            elif conn.topic in per_step:
                steps.setdefault(conn.topic, set()).add((int(msg.data[0]), int(msg.data[1])))
        assert counts == {t: c.msgcount for t, c in topics.items()}
        assert reader.message_count == sum(counts.values())
    assert sum(counts[f"/{r}/action"] for r in ROBOTS) > 100
    assert counts["/arena/step"] > 100 and counts["/trainer/metrics"] >= 1
    assert counts["/trainer/policy_onnx"] == counts["/trainer/weights"] >= 2
    # the whole run is in the bag (the arena waited for the recorder): the first episode's start,
    # and every step of every episode that ended, on the arena's step and every robot's utility
    assert (
        "ivrl_record reads every team topic; starting"
        in (recorded / "logs" / "arena.log").read_text()
    )
    assert events[0] == {**events[0], "event": "start", "episode": 0}, events[0]
    ended = {e["episode"]: e["steps"] for e in events if e["event"] == "end"}
    assert len(ended) >= 6
    for topic in per_step:
        got = steps[topic]
        for episode, n in ended.items():
            missing = {(episode, t) for t in range(n)} - got
            assert not missing, (topic, sorted(missing)[:5], len(missing))
    # the ONNX agents acted with the trainer's updated models, not only the first one
    assert max(versions) >= 1, versions
    by_type = first
    assert json.loads(on_topic["/arena/info"].data)["scenario"] == SCENARIO
    assert json.loads(on_topic["/trainer/metrics"].data)["updates"] >= 1
    f32 = by_type["std_msgs/msg/Float32MultiArray"]
    assert f32.layout.dim[0].label.startswith("episode,step,") and f32.data.dtype == np.float32
    i32 = by_type["std_msgs/msg/Int32MultiArray"]
    assert i32.layout.dim[0].label == "episode,step,action,policy_version" and len(i32.data) == 4
    blob = by_type["std_msgs/msg/UInt8MultiArray"]
    assert blob.layout.dim[0].label.split(",")[0] in ("weights_blob", "onnx_blob")
    assert bytes(blob.data[:4]) == b"IVRL"
    assert by_type["nav_msgs/msg/Odometry"].header.frame_id
    assert by_type["visualization_msgs/msg/MarkerArray"].markers
    assert by_type["rosgraph_msgs/msg/Clock"].clock.sec >= 0
    twist = by_type["geometry_msgs/msg/Twist"]
    assert abs(twist.linear.x) <= 1.0 and abs(twist.linear.y) <= 1.0


@pytest.mark.slow
def test_foxglove_mcap_ros2_decoder_reads_every_channel(recorded):
    """Foxglove's own MCAP + ROS 2 libraries (mcap, mcap-ros2-support) decode a message of every
    channel from the schemas in the file (what the Foxglove app does with an .mcap)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    decoded = {}
    with open(bag.bag_file(recorded / "bag"), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        for schema, channel, _, msg in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            decoded.setdefault(channel.topic, msg)
    assert set(decoded) == {t for t, _, _ in team_topics(ROBOTS, "lockstep")}
    assert decoded["/arena/step"].layout.dim[0].label.startswith("episode,step,reward")
    assert decoded["/ugv_0/odom"].header.frame_id == "world"


@pytest.mark.slow
def test_replay_into_a_fresh_graph_gives_the_same_counts(recorded):
    topics = bag.read_topics(recorded / "bag")
    domain = procs.unique_domain_id(os.getpid() + 73)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    probe = Probe("replay_test", domain_id=domain)
    try:
        for t, info in topics.items():
            reader_qos = qos.from_bag_dicts(info.qos)
            reader_qos.depth = 1000  # a test reader that keeps every message
            probe.listen(t, message_class(info.type), reader_qos)
        rate = 4.0
        stamps = [m.stamp_ns for m in bag.read_messages(recorded / "bag")]
        recorded_s = (max(stamps) - min(stamps)) / 1e9
        t0 = time.monotonic()
        replay = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "ivrl_ros.nodes.replay",
                str(recorded / "bag"),
                "--rate",
                str(rate),
                "--wait-subscribers",
                "1",
            ],
            env=_env(domain),
            cwd=str(REPO),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        try:
            want = {t: info.count for t, info in topics.items()}
            got = lambda: {t: len(probe.received[t]) for t in topics}
            try:  # the replay takes recorded_s / rate, after its start-up and discovery
                probe.wait_for(lambda: got() == want, 90 + 2 * recorded_s / rate, "the counts")
            except TimeoutError:
                short = {t: (got()[t], n) for t, n in want.items() if got()[t] != n}
                if replay.poll() is None:
                    replay.kill()
                raise AssertionError(
                    f"replayed (received, recorded) differ on {short} after "
                    f"{time.monotonic() - t0:.0f} s (recorded {recorded_s:.0f} s);"
                    f" ivrl_replay said: {replay.stdout.read()[-2000:]}"
                ) from None
            probe.wait_for(lambda: replay.poll() is not None, 30, "ivrl_replay to exit")
        finally:
            if replay.poll() is None:
                replay.kill()
        out = replay.stdout.read()
        assert replay.returncode == 0, out
        assert f"published {sum(want.values())} messages on {len(want)} topics" in out
        assert time.monotonic() - t0 >= 0.9 * recorded_s / rate  # it kept the recorded timing
        assert got() == want  # and nothing beyond
    finally:
        probe.close()


def test_recorder_is_ready_only_once_every_team_topic_has_matched_its_publisher(tmp_path):
    """``ivrl_record --scenario`` latches /recorder/ready (what ``wait_for_recorder`` waits for)
    only after each team topic has a matched publisher: with one missing it stays silent."""
    from std_msgs.msg import String

    domain = procs.unique_domain_id(os.getpid() + 77)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    probe = Probe("ready_test", domain_id=domain)
    group = procs.NodeGroup(_env(domain), tmp_path / "logs", cwd=str(REPO))
    try:
        ready = probe.listen(tc.RECORDER_READY, String, qos.LATCHED_QOS)
        group.start("recorder", "recorder", "-o", str(tmp_path / "bag"), "--scenario", SCENARIO)
        team = team_topics(ROBOTS, "lockstep")
        types = {t: type_name for t, type_name, _ in team}
        last = "/arena/step"
        pubs = {
            t: probe.publisher(t, message_class(type_name), profile)
            for t, type_name, profile in team
            if t != last
        }
        probe.wait_for(
            lambda: all(p.get_subscription_count() for p in pubs.values()),
            60,
            "the recorder matched on every topic but the last",
        )
        with pytest.raises(TimeoutError):  # a bounded look: nothing may come while one is missing
            probe.wait_for(lambda: ready, 3.0, "no ready yet")
        probe.publisher(last, message_class(types[last]), qos.step_qos("lockstep"))
        probe.wait_for(lambda: ready, 60, f"{tc.RECORDER_READY} after the last publisher")
        said = json.loads(ready[0].data)
        assert said["node"] == "/ivrl_record" and sorted(said["topics"]) == sorted(types)
        assert "has matched its publisher" in group.log("recorder")
    finally:
        group.stop_all()
        probe.close()


def test_message_definitions_and_bag_errors(tmp_path):
    for type_name in ("visualization_msgs/msg/MarkerArray", "nav_msgs/msg/Odometry"):
        text = bag.message_definition(type_name)
        assert type_name in get_types_from_msg(text, type_name)
    with pytest.raises(bag.BagError, match="not installed"):
        bag.message_definition("no_such_msgs/msg/Thing")
    w = bag.BagWriter(tmp_path / "b")
    w.close()
    with pytest.raises(bag.BagError, match="already holds a bag"):
        bag.BagWriter(tmp_path / "b")
    with pytest.raises(bag.BagError, match="no such bag folder"):
        bag.read_topics(tmp_path / "missing")
    out = subprocess.run(
        [sys.executable, "-m", "ivrl_ros.nodes.replay", str(tmp_path / "missing")],
        env=_env(procs.unique_domain_id(os.getpid() + 75)),
        cwd=str(REPO),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "no such bag folder" in out.stderr
    for args, says in (
        (["--topics", "(["], "bad topic regular expression '(['"),
        (["--rate", "-1"], "--rate must be >= 0"),
    ):
        out = subprocess.run(
            [sys.executable, "-m", "ivrl_ros.nodes.replay", str(tmp_path / "b"), *args],
            env=_env(procs.unique_domain_id(os.getpid() + 75)),
            cwd=str(REPO),
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert out.returncode != 0 and says in out.stderr, out.stderr
