"""agent_node as a real process over DDS: acting, bad input, weights hot-swap and latching."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rcl_interfaces.msg import Log
from std_msgs.msg import Float32MultiArray, Int32MultiArray, String, UInt8MultiArray

import sim
from ivrl_ros.learning.training_state import TrainingState, actor_spec, new_actor
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos
from ivrl_ros.nodes.probe import Probe

pytestmark = pytest.mark.timeout(240)
SCENARIO = "heterogeneous_melee"
ROBOT = "ugv_0"
REPO = Path(__file__).resolve().parents[1]


class Rig:
    def __init__(self, tmp: Path, offset: int = 11):
        self.domain = procs.unique_domain_id(os.getpid() + offset)
        env = procs.ros_env(self.domain)
        env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.nodes = procs.NodeGroup(env, tmp / "logs", cwd=str(REPO))
        self.probe = Probe("agent_test", domain_id=self.domain)
        self.probe.listen_rosout()
        self.env = sim.make_env(SCENARIO, seed=0)
        self.env.reset(seed=1)
        info = self.env.get_env_info()
        self.d, self.A, self.K = info["obs_shape"], info["n_actions"], info["n_needs"]
        self.episode, self.step = 0, 0
        self.weights_pub = self.probe.publisher(
            tc.TRAINER_WEIGHTS, UInt8MultiArray, qos.LATCHED_QOS
        )
        self.spec_pub = self.probe.publisher(tc.TRAINER_ACTOR_SPEC, String, qos.LATCHED_QOS)
        self.robots = {}
        self.version = 0  # the policy version ROBOT acts with (set by the fixture, swap_to)
        self._last_version = 100  # above every checkpoint's version

    def next_version(self) -> int:
        """A policy version above every one this rig has handed out: tests that publish
        weights take fresh ones, so none depends on which test ran before."""
        self._last_version += 1
        return self._last_version

    def add_robot(
        self, robot: str, *params: str, params_file: Path | None = None, wait: bool = True
    ) -> None:
        p = self.probe
        p.publisher(tc.robot_topic(robot, tc.OBS), Float32MultiArray, qos.LOCKSTEP_QOS)
        p.listen(tc.robot_topic(robot, tc.ACTION), Int32MultiArray, qos.LOCKSTEP_QOS)
        p.listen(tc.robot_topic(robot, tc.NEEDS), Float32MultiArray, qos.LOCKSTEP_QOS)
        p.listen(tc.robot_topic(robot, tc.CMD_VEL), Twist, 100)
        args = ["--ros-args", "-r", f"__ns:=/{robot}"]
        if params_file is not None:
            args += ["--params-file", str(params_file)]
        for q in params:
            args += ["-p", q]
        self.nodes.start(robot, "agent_node", *args)
        if wait:  # an agent reads its observations once it has a policy
            p.wait_subscribed(tc.robot_topic(robot, tc.OBS), 1, 90)

    def actions(self, robot=ROBOT):
        return self.probe.received[tc.robot_topic(robot, tc.ACTION)]

    def next_key(self, new_episode=False):
        if new_episode or self.step >= 70:  # agents reject steps beyond the episode limit (80)
            self.episode, self.step = self.episode + 1, 0
        else:
            self.step += 1
        return self.episode, self.step

    def send(self, msg, robot=ROBOT):
        self.probe.publish(tc.robot_topic(robot, tc.OBS), msg)

    def act(self, robot=ROBOT, new_episode=False, timeout=20.0):
        """Send a valid observation; return (action record, needs record, twist)."""
        e, t = self.next_key(new_episode)
        obs, avail = self.env.get_obs()[0], self.env.get_avail_actions()[0]
        n0 = len(self.actions(robot))
        self.send(tc.encode_obs(e, t, False, obs, avail), robot)
        topic = lambda name: self.probe.received[tc.robot_topic(robot, name)]
        self.probe.wait_for(
            lambda: (
                len(topic(tc.ACTION)) > n0
                and len(topic(tc.NEEDS)) > n0
                and len(topic(tc.CMD_VEL)) > n0
            ),
            timeout,
            f"{robot} answer {e},{t}",
        )
        a = tc.decode_action(topic(tc.ACTION)[n0])
        w = tc.decode_needs(topic(tc.NEEDS)[n0], self.K)
        assert (a.episode, a.step) == (e, t) and (w.episode, w.step) == (e, t)
        return a, w, topic(tc.CMD_VEL)[n0], avail

    def log_mark(self) -> int:
        """A mark in the recorded log: :meth:`expect_error` ``since`` it sees only later lines."""
        return len(self.probe.rosout)

    def expect_error(self, contains: str, node: str, timeout=10.0, since: int = 0) -> Log:
        """Wait for an error line of ``node`` containing ``contains`` (logged after ``since``)."""

        def found():
            later = {id(m) for m in self.probe.rosout[since:]}
            return [m for m in self.probe.logs(node, Log.ERROR, contains) if id(m) in later]

        self.probe.wait_for(found, timeout, f"error '{contains}' from {node}")
        return found()[-1]

    def publish_weights(self, actor) -> None:
        self.spec_pub.publish(tc.encode_json(actor_spec(actor)))
        self.weights_pub.publish(tc.encode_blob(actor.weights_blob(), actor.version))

    def swap_to(self, actor) -> None:
        """Publish ``actor`` (newer than ROBOT's policy) and wait until ROBOT acts with it."""
        self.publish_weights(actor)
        self.probe.wait_for(
            lambda: self.probe.logs(
                "agent", None, f"{ROBOT}: hot-swapped to policy version {actor.version}"
            ),
            20,
            f"{ROBOT}'s hot swap to version {actor.version}",
        )
        self.version = actor.version

    def close(self):
        self.nodes.stop_all()
        self.probe.close()


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("agent")
    r = Rig(tmp)
    ck = tmp / "policy.pt"
    TrainingState(new_actor(SCENARIO, version=2)).save(ck)
    try:
        r.add_robot(ROBOT, f"checkpoint:={ck}", "seed:=0")
        r.version = 2
        yield r
    finally:
        r.close()


def test_obs_gives_action_in_mask_needs_on_simplex_and_matching_twist(rig):
    assert rig.probe.logs("agent", None, f"{ROBOT}: policy version 2 from checkpoint")
    for k in range(6):
        a, w, twist, avail = rig.act(new_episode=(k == 3))
        assert avail[a.action] == 1, f"action {a.action} not in mask {avail}"
        # the checkpoint's version 2, or the last one a test swapped in
        assert a.policy_version == rig.version and w.extra == rig.version
        assert w.values.shape == (rig.K,) and np.all(w.values >= 0)
        assert abs(float(w.values.sum()) - 1.0) < 1e-5
        d = sim.move_direction(a.action)
        expect = (0.0, 0.0) if d is None else (float(d[0]), float(d[1]))
        assert (twist.linear.x, twist.linear.y) == pytest.approx(expect)
        assert twist.angular.z == 0.0


def _bad_obs(rig, kind):
    e, t = rig.episode, rig.step + 1
    obs, avail = rig.env.get_obs()[0].copy(), rig.env.get_avail_actions()[0].copy()
    if kind == "short":
        msg = tc.encode_obs(e, t, False, obs[:-1], avail)
        return msg, f"expected {3 + rig.d + rig.A} floats, got {2 + rig.d + rig.A}"
    if kind == "nan":
        obs[3] = np.nan
        return tc.encode_obs(e, t, False, obs, avail), "non-finite values (NaN/inf) at indices [3]"
    if kind == "old":
        return tc.encode_obs(e, max(0, rig.step - 1), False, obs, avail), "not newer than"
    if kind == "no_action":
        return tc.encode_obs(e, t, False, obs, np.zeros_like(avail)), "no available action"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["short", "nan", "old", "no_action"])
def test_bad_observation_is_logged_not_answered_and_node_keeps_acting(rig, kind):
    rig.act()
    msg, error = _bad_obs(rig, kind)
    n0, mark = len(rig.actions()), rig.log_mark()
    rig.send(msg)
    rig.expect_error(error, "agent", since=mark)
    rig.probe.spin(0.2)  # anything the bad message caused would have arrived by now
    assert len(rig.actions()) == n0
    rig.act()


@settings(
    max_examples=12,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.lists(st.floats(width=32, allow_nan=True, allow_infinity=True), max_size=100))
def test_fuzzed_observations_never_break_the_node(rig, data):
    n0 = len(rig.actions())
    rig.send(Float32MultiArray(data=data))
    rig.probe.spin(0.05)
    # a random array is only answered if it happens to be a valid, newer observation
    for m in rig.actions()[n0:]:
        rec = tc.decode_action(m)
        rig.episode, rig.step = max((rig.episode, rig.step), (rec.episode, rec.step))
    rig.act()


def test_weights_hot_swap_is_used_and_bad_blobs_are_rejected(rig):
    v_old, v = rig.next_version(), rig.next_version()
    new = new_actor(SCENARIO, seed=1, version=v)
    rig.swap_to(new)
    a, w, _, _ = rig.act()
    assert a.policy_version == v and w.extra == v

    good = new.weights_blob()
    bad = {
        "checksum mismatch": good[:-1] + bytes([good[-1] ^ 1]),
        "truncated": good[:20],
        "wrong magic": b"NOTABLOB" + good[8:],
        "weight blob format 1": good[:8] + (1).to_bytes(2, "big") + good[10:],
        "does not fit this actor": new_actor(
            "homogeneous_long_range", seed=0, version=rig.next_version()
        ).weights_blob(),
    }
    for error, blob in bad.items():
        mark = rig.log_mark()
        rig.weights_pub.publish(tc.encode_blob(blob, 9))
        log = rig.expect_error(error, "agent", since=mark)
        assert "rejected weight blob" in log.msg
        a, _, _, _ = rig.act()
        assert a.policy_version == v  # still the last good weights
    older = new_actor(SCENARIO, seed=2, version=v_old)
    rig.weights_pub.publish(tc.encode_blob(older.weights_blob(), v_old))
    rig.probe.wait_for(
        lambda: rig.probe.logs(
            "agent",
            Log.WARN,
            f"{ROBOT}: ignoring weights version {v_old}, older than the current {v}",
        ),
        10,
        "older blob",
    )
    assert rig.act()[0].policy_version == v
    rig.publish_weights(new)  # leave a good latched blob behind


def test_late_agent_receives_latched_weights(rig):
    latest = new_actor(SCENARIO, seed=3, version=rig.next_version())
    rig.swap_to(latest)
    rig.add_robot("uav_3")  # no checkpoint: builds from the latched spec + blob
    # its log line comes over /rosout on its own path: wait for it
    rig.probe.wait_for(
        lambda: rig.probe.logs(
            "agent", None, f"uav_3: policy version {latest.version} from /trainer/weights"
        ),
        30,
        "uav_3's log of the latched weights",
    )
    a, _, _, _ = rig.act(robot="uav_3")
    assert a.policy_version == latest.version


def test_spec_for_an_env_without_this_robot_is_logged_and_policies_are_kept(rig):
    """Trainer weights for an env this robot is not part of: a waiting agent logs it and keeps
    running (a callback never exits the node), an acting one keeps answering with its version;
    the right spec + blob then reach the waiting one."""
    acting = rig.act()[0].policy_version
    errors = lambda text: rig.probe.logs("agent", Log.ERROR, text)
    n_misfit = len(errors("does not fit this actor"))
    rig.publish_weights(
        new_actor("homogeneous_long_range", seed=0, version=rig.next_version())
    )  # ugv_0..2
    rig.add_robot("uav_4", wait=False)
    rig.probe.wait_for(lambda: errors("uav_4: rejected actor spec"), 90, "uav_4 rejecting the spec")
    assert "namespace /uav_4 is not one of the env's agents" in errors("uav_4: rejected")[-1].msg
    rig.probe.wait_for(
        lambda: len(errors("does not fit this actor")) > n_misfit,
        20,
        "the acting agents rejecting the blob",
    )
    assert rig.act()[0].policy_version == acting  # still the last good weights
    assert rig.nodes.procs["uav_4"].poll() is None, rig.nodes.log("uav_4")

    good = new_actor(SCENARIO, seed=5, version=rig.next_version())
    rig.swap_to(good)
    rig.probe.wait_subscribed(tc.robot_topic("uav_4", tc.OBS), 1, 60)
    assert rig.act(robot="uav_4")[0].policy_version == good.version
    assert rig.act()[0].policy_version == good.version


def test_parameters_from_a_params_file(rig, tmp_path):
    ck = tmp_path / "greedy.pt"
    # a version above every blob the rig hands out, so that ugv_2 keeps its checkpoint's policy
    TrainingState(new_actor(SCENARIO, seed=4, version=10_000)).save(ck)
    text = (REPO / "config" / "nodes" / "agent.yaml").read_text()
    text = text.replace('checkpoint: ""', f'checkpoint: "{ck}"').replace(
        "greedy: false", "greedy: true"
    )
    assert str(ck) in text and "greedy: true" in text
    f = tmp_path / "agent.yaml"
    f.write_text(text)
    rig.add_robot("ugv_2", params_file=f)
    rig.probe.wait_for(
        lambda: rig.probe.logs("agent", None, f"ugv_2: policy version 10000 from checkpoint {ck}"),
        20,
        "ckpt log",
    )
    first = [rig.act(robot="ugv_2")[0].action for _ in range(3)]
    rig.env.reset(seed=1)
    # greedy: the same observation sequence from a new episode gives the same actions
    again = [rig.act(robot="ugv_2", new_episode=(k == 0))[0].action for k in range(3)]
    assert first == again
