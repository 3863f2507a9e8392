"""Property-based fuzzing (hypothesis) of every subscribed topic of every node, against real
node processes (issue 9): after each fuzzed message the node is alive, it answers the next valid
message correctly, what it refused it logged with a specific error (never the callback guard's
"unexpected error"), and its memory stays within a bound. Examples are few so the file runs in
about two minutes."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rcl_interfaces.msg import Log
from scripted_team import ScriptedTeam
from std_msgs.msg import (
    Float32MultiArray,
    Int32MultiArray,
    MultiArrayDimension,
    String,
    UInt8MultiArray,
)
from test_ros_agent import SCENARIO, Rig
from test_ros_hardening import rss_mb

import sim
from ivrl_ros.learning.training_state import TrainingState, new_actor
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos
from ivrl_ros.nodes.probe import Probe

pytestmark = pytest.mark.timeout(400)
REPO = Path(__file__).resolve().parents[1]
INFO = sim.make_env(SCENARIO).get_env_info()
D, A, N, K, S = (
    INFO["obs_shape"],
    INFO["n_actions"],
    INFO["n_agents"],
    INFO["n_needs"],
    INFO["state_shape"],
)
FUZZ = settings(
    max_examples=15,
    deadline=None,
    derandomize=True,
    suppress_health_check=[
        HealthCheck.function_scoped_fixture,
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
    ],
)
RSS_GROWTH_MB = 60
UNEXPECTED = "unexpected error"

# -- strategies ---------------------------------------------------------------------------------
nasty_float = st.one_of(
    st.floats(width=32),
    st.sampled_from([3.4e38, -3.4e38, 1e6, 1.5e6, 0.0, float("nan"), float("inf")]),
)
nasty_int = st.one_of(
    st.integers(-(2**31), 2**31 - 1),
    st.sampled_from([0, 1, -1, 2**24 - 1, 2**24, 2**31 - 1, -(2**31)]),
)


def f32_msg(values, label="fuzz") -> Float32MultiArray:
    m = Float32MultiArray(
        data=[float(np.float32(v)) if np.isfinite(v) else float(v) for v in values]
    )
    m.layout.dim = [MultiArrayDimension(label=label, size=len(values), stride=len(values))]
    return m


@st.composite
def record(draw, n: int):
    """A float record: sometimes the right length with a plausible header, always hostile."""
    if draw(st.booleans()):
        return draw(st.lists(nasty_float, max_size=2 * n + 5))
    vals = draw(st.lists(st.sampled_from([0.0, 1.0, 0.5]), min_size=n, max_size=n))
    for _ in range(draw(st.integers(1, 4))):
        vals[draw(st.integers(0, n - 1))] = draw(st.one_of(nasty_float, nasty_int.map(float)))
    return vals


json_text = st.one_of(
    st.text(max_size=60),
    st.recursive(
        st.none()
        | st.booleans()
        | st.integers()
        | st.floats(allow_nan=False)
        | st.text(max_size=10),
        lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4),
        max_leaves=10,
    ).map(lambda o: __import__("json").dumps(o)),
)


# -- agent_node ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def agent(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz_agent")
    r = Rig(tmp, offset=53)
    ck = tmp / "policy.pt"
    TrainingState(new_actor(SCENARIO, version=3)).save(ck)
    r.episode_pub = r.probe.publisher(tc.ARENA_EPISODE, String, qos.EVENTS_QOS)
    try:
        r.add_robot("ugv_0", f"checkpoint:={ck}", "seed:=0")
        r.act()
        r.rss0 = rss_mb(r.nodes.procs["ugv_0"].pid)
        yield r
    finally:
        r.close()


def agent_still_right(rig, n_logs_before: int, answered_or_logged=True):
    """The next valid observation is answered correctly; nothing reached the guard."""
    assert rig.nodes.procs["ugv_0"].poll() is None, rig.nodes.log("ugv_0")[-3000:]
    a, w, _, avail = rig.act(timeout=30)
    assert avail[a.action] == 1 and abs(float(w.values.sum()) - 1) < 1e-4
    assert not rig.probe.logs("agent", Log.ERROR, UNEXPECTED)
    assert rss_mb(rig.nodes.procs["ugv_0"].pid) < rig.rss0 + RSS_GROWTH_MB


def agent_logged_since(rig, n0):
    return len([m for m in rig.probe.logs("agent", Log.WARN) if "ugv_0" in m.msg]) > n0


@FUZZ
@given(values=record(3 + D + A))
def test_agent_obs(agent, values):
    n_logs = len([m for m in agent.probe.logs("agent", Log.WARN) if "ugv_0" in m.msg])
    n0 = len(agent.actions())
    agent.send(f32_msg(values))
    agent.probe.spin(0.05)
    answers = agent.actions()[n0:]
    for m in answers:  # a fuzzed message that is a valid, newer observation is answered
        rec = tc.decode_action(m)
        agent.episode, agent.step = max((agent.episode, agent.step), (rec.episode, rec.step))
    if not answers:
        agent.probe.wait_for(
            lambda: agent_logged_since(agent, n_logs),
            10,
            "a specific error for the refused observation",
        )
    if agent.step >= 70 or agent.episode >= tc.FLOAT_INT_LIMIT - 2:
        agent.episode, agent.step = agent.episode + 1, -1
    if agent.episode >= tc.FLOAT_INT_LIMIT - 2:  # a fuzzed id at the top: the arena resets it
        agent.episode_pub.publish(tc.encode_json({"event": "start", "episode": 0}))
        agent.probe.spin(0.2)
        agent.episode, agent.step = 0, -1
    agent_still_right(agent, n_logs)


@st.composite
def blob_bytes(draw):
    good = new_actor(SCENARIO, seed=1, version=9).weights_blob()
    kind = draw(st.sampled_from(["random", "header", "truncate", "flip"]))
    if kind == "random":
        return draw(st.binary(max_size=300))
    b = bytearray(good)
    if kind == "header":
        off = draw(st.integers(8, 91))
        b[off] = draw(st.integers(0, 255)) ^ (b[off] or 1)
        return bytes(b)
    if kind == "truncate":
        return bytes(b[: draw(st.integers(0, len(b) - 1))])
    off = draw(st.integers(92, len(b) - 1))
    b[off] ^= 1 << draw(st.integers(0, 7))
    return bytes(b)


@FUZZ
@given(blob=blob_bytes())
def test_agent_weights(agent, blob):
    n_logs = len([m for m in agent.probe.logs("agent", Log.WARN) if "ugv_0" in m.msg])
    agent.weights_pub.publish(tc.encode_blob(blob, 0))
    agent.probe.wait_for(lambda: agent_logged_since(agent, n_logs), 10, "the blob's refusal")
    agent_still_right(agent, n_logs)
    assert agent.act()[0].policy_version == 3


@settings(FUZZ, max_examples=8)
@given(text=json_text)
def test_agent_actor_spec(agent, text):
    agent.spec_pub.publish(String(data=text))  # ignored while acting; never a crash
    agent.probe.spin(0.05)
    agent_still_right(agent, 0)


@settings(FUZZ, max_examples=10)
@given(
    event=st.one_of(
        json_text,
        st.builds(
            lambda e: __import__("json").dumps({"event": "start", "episode": e}),
            st.one_of(nasty_int, st.booleans(), st.floats(), st.text(max_size=3)),
        ),
    )
)
def test_agent_episode_events(agent, event):
    import json

    agent.episode_pub.publish(String(data=event))
    agent.probe.spin(0.1)
    try:
        ev = json.loads(event)
    except ValueError:
        ev = None
    if (
        isinstance(ev, dict)
        and ev.get("event") == "start"
        and type(ev.get("episode")) is int
        and 0 <= ev["episode"] < tc.FLOAT_INT_LIMIT
    ):
        agent.episode, agent.step = ev["episode"], -1  # the agent follows the arena's clock
        if agent.episode >= tc.FLOAT_INT_LIMIT - 2:
            agent.episode_pub.publish(tc.encode_json({"event": "start", "episode": 0}))
            agent.probe.spin(0.2)
            agent.episode = 0
    else:
        agent.episode, agent.step = agent.episode + 1, -1
        agent.episode_pub.publish(tc.encode_json({"event": "start", "episode": agent.episode}))
        agent.probe.spin(0.1)
    agent_still_right(agent, 0)


def test_agent_deep_json_episode_event_is_a_specific_error(agent):
    agent.episode_pub.publish(String(data="[" * 100_000 + "]" * 100_000))
    line = agent.expect_error("episode event: JSON nested", "agent")
    assert "exceeds the limit of 32" in line.msg
    agent_still_right(agent, 0)


def test_agent_memory_after_fuzzing(agent):
    rss = rss_mb(agent.nodes.procs["ugv_0"].pid)
    print(f"agent RSS {agent.rss0:.0f} -> {rss:.0f} MB")
    assert rss < agent.rss0 + RSS_GROWTH_MB


# -- arena_node ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def arena(tmp_path_factory):
    from test_ros_arena import make_rig

    nodes, probe = make_rig(tmp_path_factory.mktemp("fuzz_arena"), 57)
    team = ScriptedTeam(probe, D, A, K, needs=False)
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
    )
    try:
        probe.wait_for(lambda: len(steps) > 3, 90, "the first steps")
        nodes.rss0 = rss_mb(nodes.procs["arena"].pid)
        yield nodes, probe, team, steps
    finally:
        nodes.stop_all()
        probe.close()


@FUZZ
@given(
    robot=st.integers(0, N - 1),
    values=st.one_of(
        st.lists(nasty_int, max_size=8),
        st.tuples(st.integers(0, 3), st.integers(0, 90), nasty_int, nasty_int).map(list),
    ),
)
def test_arena_actions(arena, robot, values):
    nodes, probe, team, steps = arena
    name = INFO["agent_names"][robot]
    n_err = len(probe.logs("arena", Log.ERROR))
    msg = Int32MultiArray(data=[int(v) for v in values])
    probe.publish(tc.robot_topic(name, tc.ACTION), msg)
    n0 = len(steps)
    probe.wait_for(lambda: len(steps) > n0, 30, "the arena stepping on")
    assert nodes.procs["arena"].poll() is None, nodes.log("arena")[-3000:]
    assert not probe.logs("arena", Log.ERROR, UNEXPECTED)
    assert rss_mb(nodes.procs["arena"].pid) < nodes.rss0 + RSS_GROWTH_MB
    # a refused action is logged (a fuzzed action that happens to fit the open step is taken)
    e = tc.decode_step(steps[-1], N).episode
    fits = len(values) == 4 and values[0] == e
    if not fits:
        probe.wait_for(
            lambda: (
                len(probe.logs("arena", Log.ERROR)) > n_err
                or len(values) == 4
                and min(values) >= 0
                and values[2] == 0
            ),
            10,
            "the refusal",
        )


def test_arena_memory_after_fuzzing(arena):
    nodes = arena[0]
    rss = rss_mb(nodes.procs["arena"].pid)
    print(f"arena RSS {nodes.rss0:.0f} -> {rss:.0f} MB")
    assert rss < nodes.rss0 + RSS_GROWTH_MB


# -- central_trainer ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def trainer(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz_trainer")
    domain = procs.unique_domain_id(os.getpid() + 59)
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    nodes = procs.NodeGroup(env, tmp / "logs", cwd=str(REPO))
    probe = Probe("fuzz_trainer", domain_id=domain)
    probe.listen_rosout()
    dump = tmp / "episodes"
    weights = probe.listen(tc.TRAINER_WEIGHTS, UInt8MultiArray, qos.LATCHED_QOS)
    topics = {}
    for r in INFO["agent_names"]:
        for name, typ in (
            (tc.OBS, Float32MultiArray),
            (tc.ACTION, Int32MultiArray),
            (tc.NEEDS, Float32MultiArray),
            (tc.UTILITY, Float32MultiArray),
        ):
            t = tc.robot_topic(r, name)
            topics[t] = probe.publisher(t, typ, qos.LOCKSTEP_QOS)
    for t in (tc.ARENA_STATE, tc.ARENA_STEP):
        topics[t] = probe.publisher(t, Float32MultiArray, qos.LOCKSTEP_QOS)
    topics[tc.ARENA_EPISODE] = probe.publisher(tc.ARENA_EPISODE, String, qos.EVENTS_QOS)
    nodes.start(
        "trainer",
        "central_trainer",
        "--ros-args",
        "-p",
        f"scenario:={SCENARIO}",
        "-p",
        "batch_episodes:=1000",
        "-p",
        f"checkpoint_path:={tmp / 'ck.pt'}",
        "-p",
        f"episode_dump_dir:={dump}",
        "-p",
        "grace_seconds:=1.0",
    )
    try:
        probe.wait_for(lambda: weights, 120, "the trainer's weights")
        for t in topics:
            probe.wait_subscribed(t, 1, 60)
        nodes.rss0 = rss_mb(nodes.procs["trainer"].pid)
        yield nodes, probe, dump
    finally:
        nodes.stop_all()
        probe.close()


PER_STEP = [
    ("obs", 3 + D + A),
    ("needs", 3 + K),
    ("utility", 2 + K),
    ("state", 3 + S),
    ("step", 2 + len(tc.STEP_FIELDS) + 2 * N),
]


def _topic(kind, robot):
    if kind == "state":
        return tc.ARENA_STATE
    if kind == "step":
        return tc.ARENA_STEP
    return tc.robot_topic(
        INFO["agent_names"][robot], {"obs": tc.OBS, "needs": tc.NEEDS, "utility": tc.UTILITY}[kind]
    )


@FUZZ
@given(e=nasty_int, robot=st.integers(0, N - 1))
def test_trainer_forged_episode_ids(trainer, e, robot):
    """A well-formed record of any episode id the arena never started: refused (parked, when
    within assembler.MAX_AHEAD of the arena's episode), never emitted."""
    nodes, probe, _ = trainer
    obs = np.zeros(D, np.float32)
    if not 0 <= e < tc.FLOAT_INT_LIMIT:
        e = abs(e) % tc.FLOAT_INT_LIMIT
    probe.publish(_topic("obs", robot), tc.encode_obs(e, 0, False, obs, np.ones(A, np.float32)))
    probe.spin(0.05)
    assert nodes.procs["trainer"].poll() is None, nodes.log("trainer")[-3000:]
    assert not probe.logs("central_trainer", Log.ERROR, UNEXPECTED)
    assert rss_mb(nodes.procs["trainer"].pid) < nodes.rss0 + RSS_GROWTH_MB


@FUZZ
@given(data=st.data())
def test_trainer_per_step_topics(trainer, data):
    nodes, probe, _ = trainer
    kind, n = data.draw(st.sampled_from(PER_STEP + [("action", 4), ("episode", 0)]))
    robot = data.draw(st.integers(0, N - 1))
    if kind == "action":
        topic = tc.robot_topic(INFO["agent_names"][robot], tc.ACTION)
        probe.publish(topic, Int32MultiArray(data=data.draw(st.lists(nasty_int, max_size=6))))
    elif kind == "episode":
        probe.publish(tc.ARENA_EPISODE, String(data=data.draw(json_text)))
    else:
        probe.publish(_topic(kind, robot), f32_msg(data.draw(record(n))))
    probe.spin(0.05)
    assert nodes.procs["trainer"].poll() is None, nodes.log("trainer")[-3000:]
    assert not probe.logs("central_trainer", Log.ERROR, UNEXPECTED)
    assert rss_mb(nodes.procs["trainer"].pid) < nodes.rss0 + RSS_GROWTH_MB


def test_trainer_still_assembles_a_valid_episode_and_memory_is_bounded(trainer):
    """After hostile records (these, and the fuzzing if it ran before), one valid episode sent
    record by record is assembled exactly."""
    from test_ros_contract import _play

    nodes, probe, dump = trainer
    mark = len(probe.rosout)

    def each_topic_refused() -> bool:
        """Send a record a field short on each per-step topic not yet refused in a log line
        since ``mark`` (the trainer logs a topic's rejections at most once a second)."""
        lines = [m.msg for m in probe.rosout[mark:] if m.level >= Log.ERROR]
        left = [
            (kind, n)
            for kind, n in PER_STEP
            if not any(f"rejected message on {_topic(kind, 0)}:" in m for m in lines)
        ]
        for kind, n in left:
            probe.publish(_topic(kind, 0), f32_msg([0.0] * (n - 1)))
        return not left

    probe.wait_for(each_topic_refused, 30, "a refusal on each per-step topic")
    _, recs, truth = _play(seed=1)
    e = 12_000_000
    probe.publish(tc.ARENA_EPISODE, tc.encode_json({"event": "start", "episode": e}))
    probe.spin(0.2)  # (events and records travel on different topics)
    for kind, i, r in recs:
        r = dataclasses.replace(r, episode=e)
        if kind == "obs":
            probe.publish(
                _topic("obs", i),
                tc.encode_obs(e, r.step, r.final, r.obs, r.avail.astype(np.float32)),
            )
        elif kind == "state":
            probe.publish(tc.ARENA_STATE, tc.encode_state(e, r.step, bool(r.extra), r.values))
        elif kind == "action":
            probe.publish(
                tc.robot_topic(INFO["agent_names"][i], tc.ACTION),
                tc.encode_action(e, r.step, r.action, r.policy_version),
            )
        elif kind == "needs":
            probe.publish(_topic("needs", i), tc.encode_needs(e, r.step, 0, r.values))
        elif kind == "utility":
            probe.publish(_topic("utility", i), tc.encode_utility(e, r.step, r.values))
        else:
            probe.publish(tc.ARENA_STEP, tc.encode_step(r))
    path = dump / f"episode_{e:06d}.npz"
    probe.wait_for(path.exists, 30, "the valid episode assembled")
    with np.load(path) as z:
        np.testing.assert_array_equal(z["actions"], np.stack(truth["actions"]))
        np.testing.assert_array_equal(z["obs"], np.stack(truth["obs"]))
    rss = rss_mb(nodes.procs["trainer"].pid)
    print(f"trainer RSS {nodes.rss0:.0f} -> {rss:.0f} MB")
    assert rss < nodes.rss0 + RSS_GROWTH_MB
