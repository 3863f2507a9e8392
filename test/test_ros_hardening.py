"""Hardening (issue 9) against real agent_node / arena_node processes: each numbered finding
that a single message could crash, blind or hijack a node, replayed from outside."""

from __future__ import annotations

import hashlib
import os
import struct
import time
from pathlib import Path

import pytest
from rcl_interfaces.msg import Log
from scripted_team import ScriptedTeam
from std_msgs.msg import Float32MultiArray, Int32MultiArray, String, UInt8MultiArray
from test_ros_agent import SCENARIO, Rig

import sim
from ivrl_ros.learning import checkpoint as ckpt
from ivrl_ros.learning.training_state import TrainingState, new_actor
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.probe import Probe

pytestmark = pytest.mark.timeout(300)
KEY = b"hardening-test-key-0123456789abcdef"
PLAIN, KEYED = "ugv_0", "ugv_1"


def rss_mb(pid: int) -> float:
    """Resident set size of ``pid`` in MB (from /proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError(f"no VmRSS for {pid}")


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hardening")
    r = Rig(tmp, offset=41)
    ck = tmp / "policy.pt"
    TrainingState(new_actor(SCENARIO, version=2)).save(ck)
    (tmp / "key").write_bytes(KEY)
    r.episode_pub = r.probe.publisher(tc.ARENA_EPISODE, String, qos.EVENTS_QOS)
    try:
        r.add_robot(PLAIN, f"checkpoint:={ck}", "seed:=0")
        r.add_robot(KEYED, f"checkpoint:={ck}", "seed:=0", f"weights_key_file:={tmp / 'key'}")
        yield r
    finally:
        r.close()


def obs_msg(rig, e, t, x=None, avail=None):
    obs = rig.env.get_obs()[0].copy()
    if x is not None:
        obs[5] = x
    return tc.encode_obs(
        e, t, False, obs, rig.env.get_avail_actions()[0] if avail is None else avail
    )


def assert_alive_and_acting(rig, robot=PLAIN):
    assert rig.nodes.procs[robot].poll() is None, rig.nodes.log(robot)[-3000:]
    return rig.act(robot=robot)[0]


def start_event(rig, e):
    rig.episode_pub.publish(
        tc.encode_json({"event": "start", "episode": e, "seed": 0, "time": time.time()})
    )


# -- finding 1 --------------------------------------------------------------------------------
@pytest.mark.parametrize("x", [3.4e38, -3.0e38, 2e6])
def test_1_huge_finite_observation_is_rejected_and_the_agent_keeps_acting(rig, x):
    rig.act()
    n0, mark = len(rig.actions()), rig.log_mark()
    rig.send(obs_msg(rig, rig.episode, rig.step + 1, x))
    rig.expect_error("values beyond +-1e+06 at indices [5]", "agent", since=mark)
    rig.probe.spin(0.2)
    assert len(rig.actions()) == n0  # nothing published for it
    assert_alive_and_acting(rig)


def test_1_blob_with_huge_weights_is_rejected(rig):
    before = assert_alive_and_acting(rig).policy_version
    a = new_actor(SCENARIO, seed=1, version=before + 1)  # newer: refused for its values
    a.load_state_dict(
        {k: v * 1e30 if v.is_floating_point() else v for k, v in a.state_dict().items()}
    )
    mark = rig.log_mark()
    rig.weights_pub.publish(tc.encode_blob(a.weights_blob(KEY), before + 1))
    rig.expect_error("values beyond +-10000", "agent", since=mark)
    assert assert_alive_and_acting(rig).policy_version == before


# -- findings 2 and 3 -------------------------------------------------------------------------
def forge(blob: bytes, version: int) -> bytes:
    magic, fmt, flags, _, length, _, mac = struct.unpack_from(">8sHHQQ32s32s", blob)
    body = blob[ckpt.HEADER_SIZE :]
    covered = struct.pack(">8sHHQQ", magic, fmt, flags, version, length) + body
    return (
        struct.pack(
            ">8sHHQQ32s32s",
            magic,
            fmt,
            flags,
            version,
            length,
            hashlib.sha256(covered).digest(),
            mac,
        )
        + body
    )


def test_2_blob_version_2_31_is_rejected_and_the_agent_keeps_acting(rig):
    before = assert_alive_and_acting(rig).policy_version
    blob = forge(new_actor(SCENARIO, seed=1).weights_blob(), 2**31)
    rig.weights_pub.publish(tc.encode_blob(blob, 0))
    rig.expect_error("weight blob version 2147483648 out of range", "agent")
    a = assert_alive_and_acting(rig)  # before: OverflowError in pack_i32, the agent died
    assert a.policy_version == before


def test_3_relabelled_blob_is_a_checksum_mismatch(rig):
    before = assert_alive_and_acting(rig).policy_version
    blob = bytearray(new_actor(SCENARIO, seed=1, version=before + 1).weights_blob())
    struct.pack_into(">Q", blob, 12, 2**24 - 1)  # relabel, keep the old digest
    rig.weights_pub.publish(tc.encode_blob(bytes(blob), 0))
    rig.expect_error("checksum mismatch (sha256 of header and payload)", "agent")
    assert assert_alive_and_acting(rig).policy_version == before
    good = new_actor(SCENARIO, seed=1, version=before + 1)
    rig.publish_weights(good)  # a later update is still taken
    rig.probe.wait_for(
        lambda: rig.probe.logs(
            "agent", None, f"{PLAIN}: hot-swapped to policy version {before + 1}"
        ),
        20,
        "swap",
    )


# -- finding 4 --------------------------------------------------------------------------------
def test_4_huge_episode_id_no_longer_blinds_the_agent(rig):
    rig.act()
    n0 = len(rig.actions())
    rig.send(obs_msg(rig, 2**24 - 1, 0))  # a valid observation from the far future
    rig.probe.wait_for(lambda: len(rig.actions()) > n0, 10, "answer to the forged observation")
    rig.send(obs_msg(rig, rig.episode, rig.step + 1))
    rig.expect_error("not newer than episode 16777215", "agent")  # blinded ... for now
    e = rig.episode + 1
    start_event(rig, e)  # the arena starts its next episode: the clock follows it
    rig.probe.wait_for(
        lambda: rig.probe.logs("agent", Log.WARN, f"arena started episode {e}"), 10, "the reset"
    )
    rig.episode, rig.step = e, -1
    a = rig.act()[0]
    assert (a.episode, a.step) == (e, 0)
    # with the arena's episode known, a forged future episode is refused outright
    rig.send(obs_msg(rig, e + 5, 0))
    rig.expect_error(f"ahead of the arena's episode {e}", "agent")
    rig.send(obs_msg(rig, e, 5000))
    rig.expect_error("beyond the episode limit 80", "agent")
    assert rig.act()[0].step == 1


def test_7_repeated_observation_with_another_mask_is_rejected(rig):
    rig.act()
    avail = rig.env.get_avail_actions()[0].copy()
    avail[1:] = 0
    avail[1] = 1  # only "stop": a different mask for the same (episode, step)
    n0 = len(rig.actions())
    rig.send(obs_msg(rig, rig.episode, rig.step, avail=avail))
    rig.expect_error("repeated with a different avail mask", "agent")
    rig.probe.spin(0.2)
    assert len(rig.actions()) == n0


# -- finding 5 --------------------------------------------------------------------------------
def test_5_oversized_blobs_are_refused_and_memory_stays_bounded(rig):
    """Refused before the bytes are copied or parsed, and the memory comes back: with the
    project's Fast DDS profile (config/dds, history memory DYNAMIC) a sample's buffer is freed
    when it leaves the history. Under rmw_fastrtps's default (PREALLOCATED_WITH_REALLOC) the
    agent stayed ~50 MB larger after the first such blob."""
    pid = rig.nodes.procs[PLAIN].pid
    v = assert_alive_and_acting(rig).policy_version
    base = rss_mb(pid)
    sizes = []
    for _ in range(3):
        junk = b"IVRLWB\x00\x01" + os.urandom(50 * 2**20)
        n0 = len(rig.probe.logs("agent", Log.ERROR, "exceeds the cap"))
        rig.weights_pub.publish(tc.encode_blob(junk, 0))
        rig.probe.wait_for(
            lambda n0=n0: len(rig.probe.logs("agent", Log.ERROR, "exceeds the cap")) >= n0 + 2,
            60,
            "both agents refusing the blob",
        )
        assert f"{len(junk)} bytes" in rig.probe.logs("agent", Log.ERROR, "exceeds the cap")[-1].msg
        assert_alive_and_acting(rig)
        sizes.append(rss_mb(pid))
    print(
        f"agent RSS before {base:.0f} MB, after each rejected 50 MB blob "
        f"{', '.join(f'{s:.0f}' for s in sizes)} MB"
    )
    assert max(sizes) < base + 15, (base, sizes)  # no 50 MB buffer kept
    good = new_actor(SCENARIO, seed=1, version=v + 1)
    rig.publish_weights(good)  # later updates still arrive
    rig.probe.wait_for(
        lambda: rig.probe.logs(
            "agent", None, f"{PLAIN}: hot-swapped to policy version {good.version}"
        ),
        20,
        "swap",
    )


# -- finding 7 --------------------------------------------------------------------------------
def test_7_keyed_agent_takes_only_blobs_signed_with_its_key(rig):
    v = assert_alive_and_acting(rig, KEYED).policy_version
    unsigned = new_actor(SCENARIO, seed=3, version=v + 100)
    mark = rig.log_mark()
    rig.publish_weights(unsigned)
    line = rig.expect_error(f"{KEYED}: rejected weight blob", "agent", since=mark)
    assert "unsigned weight blob" in line.msg, line.msg
    wrong = new_actor(SCENARIO, seed=3, version=v + 101)
    mark = rig.log_mark()
    rig.weights_pub.publish(tc.encode_blob(wrong.weights_blob(b"w" * 32), v + 101))
    rig.expect_error("signature mismatch (HMAC-SHA256", "agent", since=mark)
    assert assert_alive_and_acting(rig, KEYED).policy_version == v
    signed = new_actor(SCENARIO, seed=3, version=v + 102)
    rig.weights_pub.publish(tc.encode_blob(signed.weights_blob(KEY), v + 102))
    rig.probe.wait_for(
        lambda: rig.probe.logs("agent", None, f"{KEYED}: hot-swapped to policy version {v + 102}"),
        20,
        "swap",
    )
    assert assert_alive_and_acting(rig, KEYED).policy_version == v + 102


def test_7_second_weights_publisher_is_logged(rig):
    extra = rig.probe.node.create_publisher(UInt8MultiArray, tc.TRAINER_WEIGHTS, qos.LATCHED_QOS)
    try:
        said = lambda robot, text: [
            m
            for m in rig.probe.logs(
                "agent", Log.ERROR, f"{robot}: 2 publishers on /trainer/weights"
            )
            if text in m.msg
        ]
        rig.probe.wait_for(
            lambda: (
                said(PLAIN, "any of them is obeyed")
                and said(KEYED, "only blobs signed with the key")
            ),
            20,
            "the plain and the keyed agent noticing the second publisher",
        )
    finally:
        rig.probe.node.destroy_publisher(extra)


# -- finding 8 --------------------------------------------------------------------------------
@pytest.mark.slow
def test_8_observations_lost_in_a_burst_are_counted_and_logged(rig, tmp_path):
    """40 episodes x 80 steps published at once to a fresh agent: its keep-last queue
    overflows. Before, the loss left no trace; now the agent counts gaps in each episode's
    steps and whole episodes it never saw, and logs the totals (at most once a second)."""
    robot = "ugv_2"
    ck = tmp_path / "burst.pt"
    TrainingState(new_actor(SCENARIO, version=2)).save(ck)
    rig.add_robot(robot, f"checkpoint:={ck}", "seed:=0")  # its own streams
    topic = tc.robot_topic(robot, tc.OBS)
    obs, avail = rig.env.get_obs()[2], rig.env.get_avail_actions()[2]
    n_ep, steps = 40, 80
    for e in range(n_ep):
        for t in range(steps):
            rig.send(tc.encode_obs(e, t, False, obs, avail), robot)
    lost = lambda: [
        m.msg for m in rig.probe.logs("agent", Log.WARN, "observations lost") if robot in m.msg
    ]
    rig.probe.wait_for(lost, 30, "a loss report")
    rig.probe.spin(3.0)  # the rest is flushed within 2 s
    got = {(r.episode, r.step) for r in map(tc.decode_action, rig.actions(robot))}
    text = lost()[-1]
    inside = int(text.split("network): ")[1].split()[0])
    whole = int(text.split("episodes and ")[1].split()[0])
    print(f"burst: {n_ep * steps} sent, {len(got)} answers received; {text}")
    assert inside + whole > 0
    assert inside + whole * 1 <= n_ep * steps - len(got)
    # alive: it answers a new stream (the burst's own reliable streams can stall for a while
    # after an overflow, in Fast DDS, with the original code too)
    fresh = Probe("fresh", domain_id=rig.domain)
    try:
        fresh.publisher(topic, Float32MultiArray, qos.LOCKSTEP_QOS)
        answers = fresh.listen(tc.robot_topic(robot, tc.ACTION), Int32MultiArray, qos.LOCKSTEP_QOS)
        fresh.wait_subscribed(topic, 1, 20)
        fresh.wait_publishers(tc.robot_topic(robot, tc.ACTION), 1, 20)
        fresh.publish(topic, tc.encode_obs(n_ep, 0, False, obs, avail))
        # answers to the burst's backlog may still arrive on the action topic first
        fresh.wait_for(
            lambda: any(tc.decode_action(m).episode == n_ep for m in answers),
            20,
            "an answer to a fresh stream",
        )
    finally:
        fresh.close()
    assert rig.nodes.procs[robot].poll() is None


# -- arena: a second publisher on a robot's action topic --------------------------------------
INFO = sim.make_env(SCENARIO).get_env_info()


@pytest.fixture(scope="module")
def arena(tmp_path_factory):
    from test_ros_arena import make_rig

    nodes, probe = make_rig(tmp_path_factory.mktemp("hard_arena"), 43)
    team = ScriptedTeam(probe, INFO["obs_shape"], INFO["n_actions"], INFO["n_needs"], needs=False)
    for r in INFO["agent_names"]:
        team.join(r)
    steps = probe.listen(tc.ARENA_STEP, Float32MultiArray, qos.LOCKSTEP_QOS)
    nodes.start(
        "arena",
        "arena_node",
        "--ros-args",
        "-p",
        f"scenario:={SCENARIO}",
        "-p",
        "step_timeout:=0.3",
        "-p",
        "wait_for_agents:=20.0",
        "-p",
        "exclusive_action_publisher:=true",
    )
    try:
        probe.wait_for(lambda: len(steps) > 3, 90, "the first steps")
        yield nodes, probe, team, steps
    finally:
        nodes.stop_all()
        probe.close()


def test_7_second_action_publisher_is_logged_and_refused_in_exclusive_mode(arena):
    nodes, probe, team, steps = arena
    robot = INFO["agent_names"][0]
    topic = tc.robot_topic(robot, tc.ACTION)
    impostor = probe.node.create_publisher(Int32MultiArray, topic, qos.LOCKSTEP_QOS)
    try:
        probe.wait_for(
            lambda: probe.logs("arena", Log.ERROR, f"2 publishers on {topic}"),
            30,
            "the arena noticing the second publisher",
        )
        probe.wait_for(
            lambda: probe.logs(
                "arena",
                Log.ERROR,
                f"rejected action from {robot}: 2 publishers on its action topic",
            ),
            20,
            "refusal",
        )
        # steps in which the robot is alive (a dead robot has nothing to fall back from)
        alive = lambda since: [
            r
            for r in (tc.decode_step(m, INFO["n_agents"]) for m in steps[since:])
            if team.alive.get((robot, r.episode, r.step))
        ]
        n0 = len(steps)
        probe.wait_for(lambda: len(alive(n0 + 1)) >= 2, 60, "steps while contested")
        assert all(r.fallback[0] for r in alive(n0 + 1))  # the contested robot falls back (stop)
    finally:
        probe.node.destroy_publisher(impostor)
    n1 = len(steps)
    probe.wait_for(
        lambda: any(not r.fallback[0] for r in alive(n1)), 60, "its actions accepted again"
    )
    assert nodes.procs["arena"].poll() is None


# -- finding 7 end to end: a keyed trainer and keyed agents ----------------------------------
@pytest.mark.slow
def test_7_keyed_trainer_and_agents(tmp_path):
    """The trainer signs blob and spec with the shared key (team: --weights-key-file); an agent
    with the key builds its policy from them; an agent with another key refuses both."""
    from test_ros_arena import make_rig

    nodes, probe = make_rig(tmp_path, 47)
    (tmp_path / "key").write_bytes(KEY)
    (tmp_path / "other").write_bytes(b"another-key-0123456789abcdef0000")
    try:
        nodes.start(
            "trainer",
            "central_trainer",
            "--ros-args",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            f"checkpoint_path:={tmp_path / 'ck.pt'}",
            "-p",
            f"weights_key_file:={tmp_path / 'key'}",
        )
        for robot, key in (("ugv_0", "key"), ("ugv_1", "other")):
            nodes.start(
                robot,
                "agent_node",
                "--ros-args",
                "-r",
                f"__ns:=/{robot}",
                "-p",
                f"weights_key_file:={tmp_path / key}",
            )
        probe.wait_for(
            lambda: probe.logs("agent", None, "ugv_0: policy version 0 from /trainer/weights"),
            120,
            "keyed adopt",
        )
        probe.wait_for(
            lambda: probe.logs("agent", Log.ERROR, "ugv_1: bad actor spec"),
            30,
            "the other key refusing the spec",
        )
        assert (
            "signature mismatch" in probe.logs("agent", Log.ERROR, "ugv_1: bad actor spec")[-1].msg
        )
        assert not probe.logs("agent", None, "ugv_1: policy version")
        assert nodes.procs["ugv_1"].poll() is None
    finally:
        nodes.stop_all()
        probe.close()
