"""agent_node as a managed (lifecycle) node and its watchdog, as real processes over DDS.

Transitions go through the standard services (``<node>/change_state``, ``<node>/get_state``,
lifecycle_msgs) from the test process; what the agent publishes is checked on its topics and
on ``/diagnostics``. Every wait is on a condition with a deadline.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import Log
from std_msgs.msg import Float32MultiArray, Int32MultiArray

import sim
from ivrl_ros.learning.training_state import TrainingState, new_actor
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos
from ivrl_ros.nodes.diagnostics import DIAGNOSTICS, values_of
from ivrl_ros.nodes.probe import Probe

pytestmark = pytest.mark.timeout(300)
SCENARIO = "heterogeneous_melee"
REPO = Path(__file__).resolve().parents[1]
T = Transition
#: the state each transition leads to when it succeeds
GOAL = {
    T.TRANSITION_CONFIGURE: "inactive",
    T.TRANSITION_ACTIVATE: "active",
    T.TRANSITION_DEACTIVATE: "inactive",
    T.TRANSITION_CLEANUP: "unconfigured",
    T.TRANSITION_ACTIVE_SHUTDOWN: "finalized",
}


def zero(twist) -> bool:
    """A Twist that stops the robot."""
    v = (twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y)
    return not any(v) and twist.angular.z == 0.0


class LifeRig:
    """Agent processes in their robot namespaces, and a probe that feeds and watches them."""

    def __init__(self, tmp: Path, offset: int):
        self.domain = procs.unique_domain_id(os.getpid() + offset)
        env = procs.ros_env(self.domain)
        env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
        self.nodes = procs.NodeGroup(env, tmp / "logs", cwd=str(REPO))
        self.probe = Probe("lifecycle_test", domain_id=self.domain)
        self.probe.listen_rosout()
        self.diags = self.probe.listen(DIAGNOSTICS, DiagnosticArray, 1000)
        self.env = sim.make_env(SCENARIO, seed=0)
        self.env.reset(seed=1)
        self.names = list(self.env.get_env_info()["agent_names"])
        self.keys: dict[str, tuple[int, int]] = {}
        self.sent: dict[str, object] = {}
        self.clients: dict[tuple[str, str], object] = {}
        self.ckpt = tmp / "policy.pt"
        TrainingState(new_actor(SCENARIO, version=2)).save(self.ckpt)

    def topic(self, robot: str, name: str) -> list:
        return self.probe.received[tc.robot_topic(robot, name)]

    def add(self, robot: str, *params: str, mode: str = "free") -> None:
        """Start ``robot``'s agent_node (its topics listened to first, so it can join)."""
        q = qos.step_qos(mode)
        self.probe.publisher(tc.robot_topic(robot, tc.OBS), Float32MultiArray, q)
        self.probe.listen(tc.robot_topic(robot, tc.ACTION), Int32MultiArray, q)
        self.probe.listen(tc.robot_topic(robot, tc.CMD_VEL), Twist, 100)
        self.keys[robot] = (0, -1)
        args = ["--ros-args", "-r", f"__ns:=/{robot}", "-p", f"mode:={mode}", "-p", "seed:=0"]
        for p in params:
            args += ["-p", p]
        self.nodes.start(robot, "agent_node", *args)

    # -- services ----------------------------------------------------------------------------
    def call(self, robot: str, srv_type, name: str, request, patience: float = 5.0):
        """``request`` to ``robot``'s ``name`` service; None if no answer came within
        ``patience`` s (the first answer to a new client can be lost while DDS is still
        matching the reply path: the service looks ready once the request path is)."""
        key = (robot, name)
        if key not in self.clients:
            self.clients[key] = self.probe.node.create_client(srv_type, f"/{robot}/agent/{name}")
        client = self.clients[key]
        self.probe.wait_for(client.service_is_ready, 90, f"{robot}'s {name} service")
        future = client.call_async(request)
        try:
            self.probe.wait_for(future.done, patience, f"{robot}'s {name} answer")
        except TimeoutError:
            client.remove_pending_request(future)
            return None
        return future.result()

    def state(self, robot: str) -> str:
        """``robot``'s lifecycle state (get_state, asked again if an answer is lost)."""
        for _ in range(8):
            res = self.call(robot, GetState, "get_state", GetState.Request())
            if res is not None:
                return res.current_state.label
        raise TimeoutError(f"no answer from {robot}'s get_state")

    def change(self, robot: str, transition: int) -> bool:
        """Request ``transition``; whether it succeeded. If the answer is lost, get_state says
        whether it happened (the node serves its services one after the other)."""
        req = ChangeState.Request(transition=Transition(id=transition))
        for _ in range(4):
            res = self.call(robot, ChangeState, "change_state", req, patience=20.0)
            if res is not None:
                return res.success
            if self.state(robot) == GOAL[transition]:
                return True
        raise TimeoutError(f"no answer from {robot}'s change_state")

    # -- observations ------------------------------------------------------------------------
    def new_obs(self, robot: str) -> tuple[int, int]:
        """The next observation of ``robot`` (kept in ``self.sent`` to re-send); its key."""
        e, t = self.keys[robot]
        e, t = (e + 1, 0) if t >= 70 else (e, t + 1)  # the episode limit is 80
        self.keys[robot] = (e, t)
        i = self.names.index(robot)
        obs, avail = self.env.get_obs()[i], self.env.get_avail_actions()[i]
        self.sent[robot] = tc.encode_obs(e, t, False, obs, avail)
        return e, t

    def answers(self, robot: str, key: tuple[int, int]) -> list:
        return [
            a
            for a in map(tc.decode_action, self.topic(robot, tc.ACTION))
            if (a.episode, a.step) == key
        ]

    def act(self, robot: str, timeout: float = 60.0):
        """A new observation, re-sent every 0.1 s (best-effort QoS) until it is answered."""
        key = self.new_obs(robot)
        self.feed(robot, lambda: bool(self.answers(robot, key)), timeout, f"{robot} acting {key}")
        return self.answers(robot, key)[0]

    def feed(self, robot: str, done, timeout: float, what: str, new: bool = False) -> None:
        """Publish ``robot``'s observation (a new one each time with ``new``) every 0.1 s
        until ``done()``."""
        due = [0.0]

        def check() -> bool:
            if done():
                return True
            if time.monotonic() >= due[0]:
                if new:
                    self.new_obs(robot)
                self.probe.publish(tc.robot_topic(robot, tc.OBS), self.sent[robot])
                due[0] = time.monotonic() + 0.1
            return False

        self.probe.wait_for(check, timeout, what)

    # -- diagnostics -------------------------------------------------------------------------
    def reports(self, robot: str, since: int = 0) -> list[dict[str, str]]:
        """The values of every ``/diagnostics`` status of ``robot``'s agent from message
        ``since`` on."""
        vals = (values_of(m, f"/{robot}/agent") for m in self.diags[since:])
        return [v for v in vals if v is not None]

    def diag(self, robot: str, pred=lambda v: True, timeout: float = 30.0, what: str = ""):
        """The values of the first ``/diagnostics`` status of ``robot``'s agent that arrives
        from now on and satisfies ``pred``."""
        n0, found = len(self.diags), []

        def check() -> bool:
            for m in self.diags[n0:]:
                v = values_of(m, f"/{robot}/agent")
                if v is not None and pred(v):
                    found.append(v)
                    return True
            return False

        self.probe.wait_for(check, timeout, what or f"diagnostics of {robot}")
        return found[0]

    def close(self) -> None:
        self.nodes.stop_all()
        self.probe.close()


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    r = LifeRig(tmp_path_factory.mktemp("lifecycle"), offset=53)
    try:
        yield r
    finally:
        r.close()


@pytest.mark.slow
def test_transitions_configure_activate_deactivate_cleanup(rig):
    """The robot acts only while active; deactivation publishes one zero Twist and nothing
    else; cleanup releases the policy and a new configure loads it again."""
    robot = "ugv_0"
    rig.add(robot, f"checkpoint:={rig.ckpt}", "autostart:=false", "obs_timeout:=0")
    assert rig.state(robot) == "unconfigured"
    v = rig.diag(robot)
    assert (v["lifecycle_state"], v["policy_version"]) == ("unconfigured", "none")
    obs_pub = rig.probe.publisher(tc.robot_topic(robot, tc.OBS), Float32MultiArray)

    assert rig.change(robot, T.TRANSITION_CONFIGURE)
    assert rig.state(robot) == "inactive"
    v = rig.diag(robot, lambda v: v["lifecycle_state"] == "inactive")
    assert v["policy_version"] == "2" and obs_pub.get_subscription_count() == 0

    assert rig.change(robot, T.TRANSITION_ACTIVATE)
    assert rig.state(robot) == "active"
    first = rig.act(robot)
    assert first.policy_version == 2

    # deactivate: a zero Twist, the observation reader gone, then silence while fed
    n_cmd, n_act = len(rig.topic(robot, tc.CMD_VEL)), len(rig.topic(robot, tc.ACTION))
    assert rig.change(robot, T.TRANSITION_DEACTIVATE)
    assert rig.state(robot) == "inactive"
    cmd = rig.topic(robot, tc.CMD_VEL)
    rig.probe.wait_for(lambda: len(cmd) > n_cmd and zero(cmd[-1]), 20, "the zero Twist")
    rig.probe.wait_for(lambda: obs_pub.get_subscription_count() == 0, 20, "obs reader gone")
    n_zero, after = len(cmd), rig.keys[robot]
    seen = rig.diag(robot)["observations"]
    n0 = len(rig.diags)
    # fed fresh observations until the agent has reported twice more: it reads none of them
    rig.feed(robot, lambda: len(rig.reports(robot, n0)) >= 2, 30, "2 reports, fed", new=True)
    v = rig.reports(robot, n0)[-1]
    assert v["lifecycle_state"] == "inactive" and v["observations"] == seen
    assert len(cmd) == n_zero, "cmd_vel published while inactive"
    late = list(map(tc.decode_action, rig.topic(robot, tc.ACTION)[n_act:]))
    assert all((a.episode, a.step) <= after for a in late), "acted while inactive"
    assert int(v["zero_twists"]) >= 1

    # activate again: acts again
    assert rig.change(robot, T.TRANSITION_ACTIVATE)
    assert rig.act(robot).policy_version == 2

    # an invalid transition is refused with one line; the node keeps acting
    assert not rig.change(robot, T.TRANSITION_CONFIGURE)
    rig.probe.wait_for(
        lambda: rig.probe.logs(
            "agent",
            Log.ERROR,
            f"{robot}: rejected lifecycle transition configure (id 1) in state active",
        ),
        20,
        "the refusal",
    )
    assert rig.act(robot).policy_version == 2

    # deactivate + cleanup: the policy is released; configure loads it again
    assert rig.change(robot, T.TRANSITION_DEACTIVATE)
    assert rig.change(robot, T.TRANSITION_CLEANUP)
    assert rig.state(robot) == "unconfigured"
    v = rig.diag(robot, lambda v: v["lifecycle_state"] == "unconfigured")
    assert v["policy_version"] == "none"
    assert rig.change(robot, T.TRANSITION_CONFIGURE) and rig.change(robot, T.TRANSITION_ACTIVATE)
    assert rig.act(robot).policy_version == 2

    # shutdown from active: the robot is stopped, the node is finalized (and keeps running)
    n_cmd = len(cmd)
    assert rig.change(robot, T.TRANSITION_ACTIVE_SHUTDOWN)
    rig.probe.wait_for(lambda: len(cmd) > n_cmd and zero(cmd[-1]), 20, "the zero Twist")
    assert rig.state(robot) == "finalized"
    assert rig.nodes.procs[robot].poll() is None, rig.nodes.log(robot)


def test_a_policy_file_that_fails_configure_leaves_the_node_unconfigured(rig, tmp_path):
    robot = "ugv_1"
    rig.add(robot, f"checkpoint:={tmp_path / 'missing.pt'}", "autostart:=false")
    assert not rig.change(robot, T.TRANSITION_CONFIGURE)
    log = rig.probe.logs("agent", Log.ERROR, f"{robot}: cannot act from checkpoint")
    assert log and "no such checkpoint" in log[-1].msg
    assert rig.state(robot) == "unconfigured"
    assert rig.diag(robot)["lifecycle_state"] == "unconfigured"
    assert not rig.change(robot, T.TRANSITION_ACTIVATE)  # refused, logged, still running
    assert rig.nodes.procs[robot].poll() is None, rig.nodes.log(robot)


@pytest.mark.slow
def test_watchdog_stops_the_robot_on_stale_input_and_it_acts_again(rig):
    """Free mode: no fresh observation for obs_timeout -> one zero Twist, one log line, a
    stale report on /diagnostics; observations again -> it acts again."""
    robot = "uav_3"
    rig.add(robot, f"checkpoint:={rig.ckpt}", "obs_timeout:=0.5")  # autostart (default)
    rig.probe.wait_subscribed(tc.robot_topic(robot, tc.OBS), 1, 90)
    rig.act(robot)
    # fed steadily (no pause longer than the timeout): reports whose window holds actions
    n0 = len(rig.diags)
    busy = lambda: [r for r in rig.reports(robot, n0) if int(r["latency_samples"]) >= 3]
    rig.feed(robot, lambda: len(busy()) >= 2, 40, "two reports with latencies", new=True)
    v, w = busy()[0], busy()[-1]
    assert 0 < float(w["latency_ms_mean"]) <= float(w["latency_ms_max"]) < 1000
    assert int(w["actions"]) > int(v["actions"]) and int(w["observations"]) > int(v["observations"])
    assert (w["stale"], w["watchdog_trips"], w["obs_timeout_s"]) == ("false", "0", "0.5")

    # no more observations: the watchdog trips once
    cmd = rig.topic(robot, tc.CMD_VEL)
    tripped = rig.diag(robot, lambda v: v["stale"] == "true", what="a stale report")
    assert tripped["watchdog_trips"] == "1" and float(tripped["obs_age_s"]) >= 0.5
    assert int(tripped["zero_twists"]) == int(w["zero_twists"]) + 1 and zero(cmd[-1])
    warn = rig.probe.logs("agent", Log.WARN, f"{robot}: no fresh observation for")
    assert len(warn) == 1 and "robot stopped (zero cmd_vel), watchdog trip 1" in warn[0].msg
    n_cmd = len(cmd)
    rig.diag(robot, lambda v: float(v["obs_age_s"]) > 1.5, what="a report 3 timeouts later")
    assert len(cmd) == n_cmd  # once per trip, not repeated
    assert len(rig.probe.logs("agent", Log.WARN, f"{robot}: no fresh observation for")) == 1

    # observations again: it acts, and while fed the report clears
    rig.act(robot)
    n0 = len(rig.diags)
    fine = lambda: [r for r in rig.reports(robot, n0) if r["stale"] == "false"]
    rig.feed(robot, lambda: bool(fine()), 30, "a clear report while fed", new=True)
    assert fine()[0]["watchdog_trips"] == "1"
    assert rig.probe.logs("agent", None, f"{robot}: observations back after")


@pytest.mark.slow
def test_watchdog_is_off_in_lockstep(rig):
    """Lockstep: the arena waits for actions (a silent arena is a paused world): no trip."""
    robot = "ugv_2"
    rig.add(robot, f"checkpoint:={rig.ckpt}", "obs_timeout:=0.3", mode="lockstep")
    rig.probe.wait_subscribed(tc.robot_topic(robot, tc.OBS), 1, 90)
    rig.act(robot)
    cmd = rig.topic(robot, tc.CMD_VEL)
    n_cmd = len(cmd)
    v = rig.diag(
        robot,
        lambda v: v["obs_age_s"] != "n/a" and float(v["obs_age_s"]) > 1.5,
        what="a report 5 timeouts after the last observation",
    )
    assert (v["watchdog_trips"], v["stale"], v["obs_timeout_s"]) == ("0", "false", "0")
    assert len(cmd) == n_cmd
    assert not rig.probe.logs("agent", Log.WARN, f"{robot}: no fresh observation")


@pytest.mark.slow
@settings(
    max_examples=15,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(tid=st.integers(0, 255), label=st.one_of(st.just(""), st.text(max_size=12)))
def test_fuzzed_transition_requests_never_break_the_node(rig, tid, label):
    """Any transition id or label on change_state: an answer, and the node keeps serving
    (its configure always fails: no checkpoint file)."""
    robot = "uav_4"
    if robot not in rig.nodes.procs:
        rig.add(robot, "checkpoint:=/nonexistent/policy.pt", "autostart:=false")
    req = ChangeState.Request(transition=Transition(id=tid, label=label))
    res = rig.call(robot, ChangeState, "change_state", req, patience=20.0)
    if res is not None:
        assert not res.success or tid in (5,) or label == "shutdown"
    assert rig.state(robot) in ("unconfigured", "finalized")
    assert rig.nodes.procs[robot].poll() is None, rig.nodes.log(robot)
