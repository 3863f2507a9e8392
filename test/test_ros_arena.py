"""arena_node as a real process: lockstep stepping, timeouts + fallback, bad actions, missing
robots, /clock, odometry and markers. The test node plays every robot. One lockstep arena for
the module: the rig starts it with the last robot missing and lets that robot join after the
first step, so every test finds the whole team answering, in any order (free-running mode:
test_ros_arena_free.py)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log
from rosgraph_msgs.msg import Clock
from scripted_team import ScriptedTeam
from std_msgs.msg import Float32MultiArray, Int32MultiArray, String
from visualization_msgs.msg import MarkerArray

import sim
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos
from ivrl_ros.nodes.probe import Probe

pytestmark = pytest.mark.timeout(240)
SCENARIO = "heterogeneous_melee"
REPO = Path(__file__).resolve().parents[1]
INFO = sim.make_env(SCENARIO).get_env_info()
NAMES = INFO["agent_names"]
D, A, N = INFO["obs_shape"], INFO["n_actions"], INFO["n_agents"]
#: the arena's wait for a robot's action: long enough that this node, answering for all five
#: robots on a loaded machine, is not late by itself (at 0.3 s it was, in a full-suite run)
STEP_TIMEOUT = 1.0


def FakeTeam(probe: Probe, mode: str = "lockstep") -> ScriptedTeam:
    """The test node answers for every robot (random available actions)."""
    return ScriptedTeam(probe, D, A, INFO["n_needs"], mode=mode, needs=False)


def make_rig(tmp: Path, offset: int):
    domain = procs.unique_domain_id(os.getpid() + offset)
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    nodes = procs.NodeGroup(env, tmp / "logs", cwd=str(REPO))
    probe = Probe("arena_test", domain_id=domain)
    probe.listen_rosout()
    return nodes, probe


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    nodes, probe = make_rig(tmp_path_factory.mktemp("arena"), 23)
    team = FakeTeam(probe)
    for r in NAMES[:-1]:  # the last robot joins late: "missing robot" first
        team.join(r)
    steps = probe.listen(tc.ARENA_STEP, Float32MultiArray, qos.LOCKSTEP_QOS)
    probe.listen(tc.ARENA_EPISODE, String, qos.EVENTS_QOS)
    probe.listen(tc.ARENA_INFO, String, qos.LATCHED_QOS)
    probe.listen(tc.CLOCK, Clock, qos.VIZ_QOS)
    probe.listen(tc.ARENA_MARKERS, MarkerArray, qos.VIZ_QOS)
    for r in NAMES:
        probe.listen(tc.robot_topic(r, tc.ODOM), Odometry, qos.VIZ_QOS)
        probe.listen(tc.robot_topic(r, tc.UTILITY), Float32MultiArray, qos.LOCKSTEP_QOS)
    nodes.start(
        "arena",
        "arena_node",
        "--ros-args",
        "-p",
        f"scenario:={SCENARIO}",
        "-p",
        "mode:=lockstep",
        "-p",
        f"step_timeout:={STEP_TIMEOUT}",
        "-p",
        "wait_for_agents:=4.0",
        "-p",
        "seed:=3",
    )
    try:
        probe.wait_for(lambda: len(steps) > 0, 60, "the first step")
        team.join(NAMES[-1])  # the late robot (test_missing_robot_is_logged_then_joins)
        probe.wait_for(
            lambda: any(not r.fallback.any() for r in _steps(steps, 1)), 30, "the whole team"
        )
        yield nodes, probe, team, steps
    finally:
        nodes.stop_all()
        probe.close()


def _steps(steps, since=0):
    return [tc.decode_step(m, N) for m in steps[since:]]


def test_missing_robot_is_logged_then_joins(rig):
    nodes, probe, team, steps = rig
    late = NAMES[-1]
    log = probe.logs("arena", Log.ERROR, "missing robots after 4s")
    assert log and late in log[-1].msg
    recs = _steps(steps)
    assert recs[0].fallback[-1] and not recs[0].fallback[:-1].any()
    # the rig let it join after the first step: from then on it answers
    n0 = len(steps)
    probe.wait_for(
        lambda: sum(not r.fallback[-1] for r in _steps(steps, n0)) >= 3, 30, f"{late} answering"
    )


def test_lockstep_steps_advance_with_every_agent(rig):
    nodes, probe, team, steps = rig
    n0 = len(steps)
    probe.wait_for(lambda: len(steps) >= n0 + 40, 60, "40 lockstep steps")
    recs = _steps(steps, n0)
    clean = [r for r in recs if not r.fallback.any()]
    assert len(clean) >= len(recs) - 1  # the first may still wait for the late joiner
    keys = [(r.episode, r.step) for r in recs]
    assert keys == sorted(keys) and len(set(keys)) == len(keys)
    info = tc.decode_json(probe.received[tc.ARENA_INFO][-1], "info")
    assert info["scenario"] == SCENARIO and info["env_info"]["agent_names"] == NAMES
    # /clock is published only once a reader has matched, so the first steps may carry none
    probe.wait_for(lambda: len(probe.received[tc.CLOCK]) >= 40, 30, "40 /clock messages")
    clocks = [m.clock.sec + m.clock.nanosec * 1e-9 for m in probe.received[tc.CLOCK]]
    assert np.all(np.diff(clocks) > 0)
    for r in NAMES:
        odom = probe.received[tc.robot_topic(r, tc.ODOM)]
        assert odom and odom[-1].header.frame_id == "world"
        assert odom[-1].child_frame_id == f"{r}/base_link"
        u = tc.decode_utility(probe.received[tc.robot_topic(r, tc.UTILITY)][-1], INFO["n_needs"])
        assert np.all(np.isfinite(u.values))
    probe.wait_for(lambda: probe.received[tc.ARENA_MARKERS], 10, "markers")
    ns = {m.ns for m in probe.received[tc.ARENA_MARKERS][-1].markers}
    assert {"team", "enemies"} <= ns


def test_a_late_reader_that_asks_for_history_gets_the_episode_events_it_missed(rig):
    """/arena/episode is written transient_local (EVENTS_HISTORY_QOS): a reader matched after
    the first events (the team's report, on a loaded machine) still gets them; an EVENTS_QOS
    reader (trainer, agents) is not handed old episodes' events."""
    nodes, probe, team, steps = rig
    seen = [m.data for m in probe.received[tc.ARENA_EPISODE]]
    assert seen and '"start"' in seen[0]  # episode 0's start, published before `late` existed
    late = Probe("late_reader", domain_id=probe.context.get_domain_id())
    try:
        history = late.listen(tc.ARENA_EPISODE, String, qos.EVENTS_HISTORY_QOS)
        fresh: list[str] = []
        live = late.node.create_subscription(
            String, tc.ARENA_EPISODE, lambda m: fresh.append(m.data), qos.EVENTS_QOS
        )

        def got_history() -> bool:
            for _ in range(20):  # serve `late`'s callbacks while `probe` keeps the team answering
                late.executor.spin_once(timeout_sec=0.0)
            return len(history) >= len(seen)

        probe.wait_for(got_history, 30, "the episode events published before the late reader")
        assert [m.data for m in history[: len(seen)]] == seen
        assert not set(fresh) & set(seen)
        late.node.destroy_subscription(live)
    finally:
        late.close()


def test_silent_agent_times_out_falls_back_logged_counted_and_arena_keeps_going(rig):
    nodes, probe, team, steps = rig
    team.silent.add("ugv_1")
    n0 = len(steps)
    try:
        probe.wait_for(
            lambda: sum(r.fallback[1] for r in _steps(steps, n0)) >= 3,
            30,
            "three fallbacks for ugv_1",
        )
    finally:
        team.silent.clear()

    def timeouts_of_ugv_1():  # /rosout may lag /arena/step; a loaded test node may be late too
        lines = probe.logs("arena", Log.ERROR, f"timed out after {STEP_TIMEOUT:.3f}s waiting for ")
        return [m for m in lines if "ugv_1" in m.msg.split("waiting for ")[1].split(";")[0]]

    try:
        probe.wait_for(lambda: len(timeouts_of_ugv_1()) >= 3, 30, "three time-out logs")
    except TimeoutError as e:
        recent = [m.msg for m in probe.logs("arena", Log.WARN)][-8:]
        raise TimeoutError(f"{e}; the arena's last lines: {recent}") from None
    logs = timeouts_of_ugv_1()
    assert "fallback action stop" in logs[-1].msg
    counts = [int(m.msg.split("(")[-1].split()[0]) for m in logs]
    assert counts == sorted(counts) and counts[-1] > counts[0]
    silent_steps = [r for r in _steps(steps, n0) if r.fallback[1]]
    assert all(r.actions[1] == sim.ACTION_STOP for r in silent_steps)
    # the silent robot alone falls back (a starved test node may make the others late once)
    assert sum(not r.fallback[[0, 2, 3, 4]].any() for r in silent_steps) >= len(silent_steps) // 2
    n1 = len(steps)
    probe.wait_for(lambda: len(steps) >= n1 + 10, 30, "steps after the silence")
    assert sum(r.fallback[1] for r in _steps(steps, n1 + 2)) <= 1  # it answers again


@pytest.mark.parametrize(
    "bad, error",
    [
        (lambda e, t: [e, t, 99, 0], "unknown action id 99"),
        (lambda e, t: [e, t, 0, 0], "is not available to robot"),
        (lambda e, t: [e + 5, t, 1, 0], "but the arena is at episode"),
        (lambda e, t: [e, t + 3, 1, 0], "but the arena is at episode"),
        (lambda e, t: [e, t], "expected 4 ints"),
    ],
)
def test_bad_action_is_rejected_with_specific_error(rig, bad, error):
    nodes, probe, team, steps = rig
    robot = next(r for r in NAMES if team.last_obs[r].avail[1:].any())  # a live robot
    team.silent.add(robot)  # hold the step open: the arena waits for this robot
    try:
        t_key = team.last_obs[robot]
        probe.wait_for(
            lambda: team.last_obs[robot] is not t_key and team.last_obs[robot].avail[1:].any(),
            30,
            "a fresh step, alive",
        )
        rec = team.last_obs[robot]
        n_err = len(probe.logs("arena", Log.ERROR, error))
        msg = Int32MultiArray()
        msg.data = [int(v) for v in bad(rec.episode, rec.step)]
        probe.publish(tc.robot_topic(robot, tc.ACTION), msg)
        probe.wait_for(lambda: len(probe.logs("arena", Log.ERROR, error)) > n_err, 10, error)
    finally:
        team.silent.clear()
    n0 = len(steps)
    probe.wait_for(lambda: len(steps) >= n0 + 5, 30, "arena keeps stepping")


def test_action_for_a_dead_robot_is_rejected(rig):
    nodes, probe, team, steps = rig
    dead = lambda: [
        r
        for r in NAMES
        if r in team.last_obs
        and not team.last_obs[r].final
        and not team.last_obs[r].avail[1:].any()
    ]
    probe.wait_for(lambda: dead() and len(dead()) < N, 120, "a dead robot in a live team")
    robot = dead()[0]
    team.silent.update(NAMES)  # hold the step open: the arena waits for the live robots
    try:
        t_key = team.last_obs[robot]
        probe.wait_for(lambda: team.last_obs[robot] is not t_key, 10, "a fresh step")
        rec = team.last_obs[robot]
        if rec.avail[1:].any() or rec.final:
            pytest.skip("the episode ended meanwhile")  # very rare: the next test run covers it
        expect = f"rejected action from {robot}: action 1 for dead robot {NAMES.index(robot)}"
        n0 = len(probe.logs("arena", Log.ERROR, expect))
        probe.publish(
            tc.robot_topic(robot, tc.ACTION),
            tc.encode_action(rec.episode, rec.step, sim.ACTION_STOP, 0),
        )
        probe.wait_for(
            lambda: len(probe.logs("arena", Log.ERROR, expect)) > n0, 10, "dead-robot error"
        )
    finally:
        team.silent.clear()
