"""obs_bridge as a real process over DDS: from odometry, battery and world entities published by
the test node it publishes the arena's observations (to 1e-6, the masks exactly); bad input on
its topics is rejected with one specific, rate-limited, counted line and the bridge keeps going;
stale input holds the step."""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float32MultiArray, String
from test_ros_bridge_fuzz import floats, marker
from visualization_msgs.msg import Marker, MarkerArray

import sim
from ivrl_ros.nodes import bridge_contract as bc
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos
from ivrl_ros.nodes.probe import Probe
from sim.bridge_world import WorldState, load_world, world_of

pytestmark = pytest.mark.timeout(240)
SCENARIO = "cooperative_mission"
REPO = Path(__file__).resolve().parents[1]
ENV = sim.make_env(SCENARIO)
INFO = ENV.get_env_info()
NAMES = INFO["agent_names"]
D, A = INFO["obs_shape"], INFO["n_actions"]
SENSOR = qos.step_qos("free")


class World:
    """The test node plays the robots and the perception: it republishes one world every 50 ms."""

    def __init__(self, probe: Probe) -> None:
        self.probe, self.env, self.silent, self.no_odom = probe, None, set(), set()
        for r in NAMES:
            probe.publisher(tc.robot_topic(r, tc.ODOM), Odometry, SENSOR)
            probe.publisher(tc.robot_topic(r, bc.BATTERY), BatteryState, SENSOR)
            probe.listen(tc.robot_topic(r, tc.OBS), Float32MultiArray, SENSOR)
        probe.publisher(bc.WORLD_ENTITIES, MarkerArray, qos.VIZ_QOS)
        probe.publisher(tc.ARENA_EPISODE, String, qos.EVENTS_QOS)
        self.timer = probe.node.create_timer(0.05, self.publish)

    def now(self) -> float:
        return self.probe.node.get_clock().now().nanoseconds * 1e-9

    def start(self, env, episode: int) -> None:
        """Publish ``env``'s world as episode ``episode`` from now on."""
        self.env, self.episode = env, episode
        ev = {"event": "start", "episode": episode, "time": self.now()}
        self.probe.publish(tc.ARENA_EPISODE, tc.encode_json(ev))
        self.publish()

    def publish(self) -> None:
        if self.env is None:
            return
        w, t = world_of(self.env), self.now()
        for i, r in enumerate(NAMES):
            x, y = w.pos[i]
            if r not in self.no_odom:
                odom = bc.encode_odom(r, t, x, y, 0.3, 1, 0)
                self.probe.publish(tc.robot_topic(r, tc.ODOM), odom)
            if r not in self.silent:
                self.probe.publish(
                    tc.robot_topic(r, bc.BATTERY), bc.encode_battery(t, w.battery[i])
                )
        st = self.env.station
        r = self.env.mission.station_radius
        msg = bc.encode_world(t, w.targets, w.known, w.rescued, st, r)
        self.probe.publish(bc.WORLD_ENTITIES, msg)

    def obs_of(self, episode: int) -> dict[str, tc.ObsRecord]:
        """The latest observation of ``episode`` per robot received so far."""
        out = {}
        for r in NAMES:
            for m in reversed(self.probe.received[tc.robot_topic(r, tc.OBS)]):
                rec = tc.decode_obs(m, D, A)
                if rec.episode == episode:
                    out[r] = rec
                    break
        return out


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    domain = procs.unique_domain_id(os.getpid() + 61)
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    nodes = procs.NodeGroup(env, tmp_path_factory.mktemp("bridge") / "logs", cwd=str(REPO))
    probe = Probe("bridge_test", domain_id=domain)
    probe.listen_rosout()
    world = World(probe)
    nodes.start(
        "obs_bridge",
        "obs_bridge",
        "--ros-args",
        "-p",
        f"scenario:={SCENARIO}",
        "-p",
        "time_scale:=5.0",
        "-p",
        "max_age:=2.0",
    )
    try:
        for r in NAMES:
            probe.wait_publishers(tc.robot_topic(r, tc.OBS), 1, 60)
        yield nodes, probe, world
    finally:
        nodes.stop_all()
        probe.close()


def _mission_states():
    """World states along a heuristic episode: at the start, with targets known, rescued."""
    env = sim.make_env(SCENARIO, seed=4)
    policy = sim.heuristic_policy(SCENARIO)
    env.reset(seed=sim.episode_seed(4, 1))
    picked, done = [], False
    while not done:
        if env.t in (0, 6) or (env.rescued.any() and len(picked) < 3):
            snap = sim.make_env(SCENARIO, seed=4)  # a frozen copy of this moment
            snap.reset(seed=sim.episode_seed(4, 1))
            load_world(snap, world_of(env))
            picked.append(snap)
        _, done, _ = env.step(policy(env))
    assert len(picked) == 3 and picked[-1].rescued.any()
    return picked


def test_bridge_observation_equals_the_arenas_over_dds(rig):
    nodes, probe, world = rig
    rejected = len(probe.logs("obs_bridge", Log.WARN, "rejected"))
    for k, env in enumerate(_mission_states()):
        episode = 10 + k
        world.start(env, episode)
        probe.wait_for(
            lambda e=episode: len(world.obs_of(e)) == len(NAMES), 30, f"episode {episode}"
        )
        got = world.obs_of(episode)
        want_obs, want_avail = env.get_obs(), env.get_avail_actions()
        for i, r in enumerate(NAMES):
            np.testing.assert_allclose(got[r].obs, want_obs[i], rtol=0, atol=1e-6)
            np.testing.assert_array_equal(got[r].avail, want_avail[i])
            assert not got[r].final
        steps = [rec.step for rec in (world.obs_of(episode)[r] for r in NAMES)]
        assert min(steps) >= 0
    assert len(probe.logs("obs_bridge", Log.WARN, "rejected")) == rejected


def _odom(r: str, t: float, x: float = 5.0, y: float = 16.0, frame: str = "world"):
    m = bc.encode_odom(r, t, x, y, 0.0, 0.0, 0.0)
    m.header.frame_id = frame
    return m


def _entity_world(t: float, ns: str = "target", mid: int = 0, text: str = "known"):
    m = bc.encode_world(t, np.zeros((4, 2)), np.zeros(4, bool), np.zeros(4, bool), (3, 16), 2.5)
    x = Marker()
    x.header = m.markers[0].header
    x.ns, x.id, x.text = ns, mid, text
    m.markers.append(x)
    return m


CASES = [
    # topic, message (built at time t), the specific reason in the log line
    ("/ugv_0/odom", lambda t: _odom("ugv_0", t, x=math.nan), "non-finite values (NaN/inf)"),
    ("/ugv_1/odom", lambda t: _odom("ugv_1", t, frame="map"), "frame_id 'map', expected 'world'"),
    ("/uav_2/odom", lambda t: _odom("uav_2", t - 0.5), "older than the last accepted"),
    ("/uav_3/odom", lambda t: _odom("uav_3", t - 10.0), "stale: stamp 10."),
    ("/ugv_0/battery", lambda t: bc.encode_battery(t + 5.0, 0.5), "s in the future"),
    ("/ugv_1/battery", lambda t: bc.encode_battery(t, math.nan), "is not a fraction in 0..1"),
    ("/uav_2/battery", lambda t: bc.encode_battery(t, 1.5), "is not a fraction in 0..1"),
    (bc.WORLD_ENTITIES, lambda t: _entity_world(t, mid=7), "unknown target id 7"),
    ("/uav_3/battery", lambda t: bc.encode_battery(t, 0.1), None),  # fine: no line
]


def test_bad_input_is_rejected_specifically_counted_and_the_bridge_keeps_going(rig):
    nodes, probe, world = rig
    env = _mission_states()[1]
    world.start(env, 20)
    probe.wait_for(lambda: len(world.obs_of(20)) == len(NAMES), 30, "episode 20")
    line_of = lambda topic: probe.logs("obs_bridge", Log.ERROR, f"rejected message on {topic}: ")
    before = {topic: len(line_of(topic)) for topic, _, _ in CASES}
    probe.spin(1.1)  # past the rate limit of any earlier test's line on these topics
    for topic, make, _ in CASES:
        probe.publish(topic, make(world.now()))  # the World's publishers
    for topic, _, reason in CASES:
        if reason is None:
            continue
        probe.wait_for(lambda t=topic: len(line_of(t)) > before[t], 20, f"a line on {topic}")
        line = line_of(topic)[before[topic]].msg
        assert reason in line and re.search(r"\[\d+ rejected on this topic\]", line), line
    assert len(line_of("/uav_3/battery")) == before["/uav_3/battery"]
    assert not probe.logs("obs_bridge", Log.ERROR, "unexpected error")
    # the bridge still publishes the world it was given, unchanged
    n0 = len(probe.received["/ugv_0/obs"])
    probe.wait_for(lambda: len(probe.received["/ugv_0/obs"]) > n0 + 5, 20, "more observations")
    got = world.obs_of(20)
    np.testing.assert_allclose(got["ugv_0"].obs, env.get_obs()[0], rtol=0, atol=1e-6)


def test_diagnostics_count_the_rejections_per_topic_with_a_warning(rig):
    """/diagnostics of obs_bridge: its documented keys, WARN while input is rejected, the
    count per topic moving with the bad messages sent."""
    from diagnostic_msgs.msg import DiagnosticArray
    from test_ros_diagnostics import documented_keys

    from ivrl_ros.nodes.diagnostics import DIAGNOSTICS, WARN, values_of

    nodes, probe, world = rig
    diags = probe.listen(DIAGNOSTICS, DiagnosticArray, 1000)
    probe.wait_for(lambda: any(values_of(m, "/obs_bridge") for m in diags), 20, "a report")
    n0 = len(diags)
    before = int(next(v for m in diags[::-1] if (v := values_of(m, "/obs_bridge")))["rejected"])
    topic = "/ugv_0/odom"
    for _ in range(5):  # best effort: paced, so the bridge's reader keeps up
        probe.publish(topic, bc.encode_odom("ugv_0", world.now(), math.nan, 1.0, 0.0, 0.0, 0.0))
        probe.spin(0.05)

    def warned() -> dict | None:
        """The values of the first WARN report of obs_bridge counting the new rejections."""
        for m in diags[n0:]:
            st = next((s for s in m.status if s.name == "/obs_bridge"), None)
            if st is not None and st.level == bytes([WARN]):
                v = values_of(m, "/obs_bridge")
                if int(v["rejected"]) > before:
                    return v
        return None

    probe.wait_for(warned, 20, "a WARN report counting the bad odometry")
    v = warned()
    assert int(v[f"rejected {topic}"]) >= 1 and float(v["rejected_per_s"]) > 0, v
    keys = {k for k in v if not k.startswith(("held_", "rejected /"))}
    assert keys == documented_keys("`obs_bridge` (WARN") - {"held_<reason>", "rejected <topic>"}


def test_a_flood_of_bad_entities_logs_a_line_a_second_with_the_count(rig):
    nodes, probe, world = rig
    what = f"rejected message on {bc.WORLD_ENTITIES}: "
    probe.spin(1.1)  # earlier lines on this topic arrive; its rate-limit window passes
    before = len(probe.logs("obs_bridge", Log.ERROR, what))
    pub = probe.publisher(bc.WORLD_ENTITIES, MarkerArray, qos.VIZ_QOS)
    sent, t_end = 0, world.now() + 2.5
    while world.now() < t_end:
        pub.publish(_entity_world(world.now(), ns="enemy", mid=3))
        sent += 1
        probe.spin(0.01)
    probe.wait_for(
        lambda: len(probe.logs("obs_bridge", Log.ERROR, what)) > before, 20, "a flood line"
    )
    probe.spin(0.5)
    lines = [m.msg for m in probe.logs("obs_bridge", Log.ERROR, what)[before:]]
    assert 1 <= len(lines) <= 4, lines  # one a second at most, not one per message
    assert all("unknown entity kind 'enemy'" in ln for ln in lines)
    counts = [int(re.search(r"\[(\d+) rejected on this topic\]", ln).group(1)) for ln in lines]
    span = counts[-1] - counts[0] + 1  # the flood's rejections from the first line to the last
    assert counts == sorted(counts) and len(lines) < span <= sent and sent > 50, (counts, sent)
    assert any("more rejected on this topic since the last line" in ln for ln in lines[1:])


def test_after_fuzzing_the_bridge_still_publishes_the_arenas_observation(rig):
    nodes, probe, world = rig
    env = _mission_states()[2]
    world.start(env, 60)
    probe.wait_for(lambda: len(world.obs_of(60)) == len(NAMES), 30, "episode 60")
    for i, r in enumerate(NAMES):
        np.testing.assert_allclose(world.obs_of(60)[r].obs, env.get_obs()[i], rtol=0, atol=1e-6)


def test_a_dead_robot_needs_no_odometry_and_its_teammates_still_observe(rig):
    nodes, probe, world = rig
    env = _mission_states()[1]
    w = world_of(env)
    battery = w.battery.copy()
    battery[3] = 0.0
    load_world(
        env, WorldState(w.pos, battery, battery > 0, w.targets, w.known, w.rescued, w.station)
    )
    world.no_odom.add("uav_3")  # a dead robot may fall silent
    try:
        world.start(env, 35)
        probe.wait_for(lambda: len(world.obs_of(35)) == len(NAMES), 30, "episode 35")
    finally:
        world.no_odom.clear()
    got = world.obs_of(35)
    for i, r in enumerate(NAMES):
        np.testing.assert_allclose(got[r].obs, env.get_obs()[i], rtol=0, atol=1e-6)
        np.testing.assert_array_equal(got[r].avail, env.get_avail_actions()[i])
    assert not got["uav_3"].obs.any() and got["uav_3"].avail.tolist() == [1] + [0] * (A - 1)


def test_stale_battery_holds_the_step_with_a_warning(rig):
    nodes, probe, world = rig
    env = _mission_states()[0]
    world.start(env, 30)
    probe.wait_for(lambda: len(world.obs_of(30)) == len(NAMES), 30, "episode 30")
    world.silent.add("uav_3")
    try:
        probe.wait_for(
            lambda: probe.logs("obs_bridge", Log.WARN, "no fresh battery from uav_3"),
            20,
            "the held-step warning",
        )
        n0 = len(probe.received["/ugv_0/obs"])
        probe.spin(0.6)
        assert len(probe.received["/ugv_0/obs"]) == n0  # nothing published while held
    finally:
        world.silent.clear()
    probe.wait_for(lambda: len(probe.received["/ugv_0/obs"]) > n0, 20, "publishing again")


@pytest.mark.parametrize("module", ["obs_bridge", "standin_base", "standin_referee"])
def test_params_files_hold_the_declared_defaults(module):
    import importlib

    import yaml

    data = yaml.safe_load((REPO / "config" / "nodes" / f"{module}.yaml").read_text())
    values = data["/**"]["ros__parameters"]
    params = importlib.import_module(f"ivrl_ros.nodes.{module}").PARAMS
    assert set(values) == {p.name for p in params}
    for p in params:
        assert values[p.name] == p.default and type(values[p.name]) is type(p.default), p.name


def test_parse_boxes_and_config_errors():
    from ivrl_ros.nodes.obs_bridge import parse_boxes

    np.testing.assert_array_equal(parse_boxes("1 2 3 4; 5,6,7,8"), [[1, 2, 3, 4], [5, 6, 7, 8]])
    assert parse_boxes("").shape == (0, 4)
    with pytest.raises(ValueError, match="obstacle '3 2 1 4' is not 'xmin ymin xmax ymax'"):
        parse_boxes("3 2 1 4")


@pytest.mark.parametrize("executable", ["obs_bridge", "standin_base", "standin_referee"])
def test_installed_executables_run_as_ros2_run_finds_them(executable):
    import subprocess

    from test_install_layout import ros2_run_path

    done = subprocess.run(
        [str(ros2_run_path("ivrl_ros", executable)), "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0 and "usage" in done.stdout.lower(), done.stderr


@pytest.mark.parametrize("module", ["obs_bridge", "standin_base", "standin_referee"])
def test_docs_parameter_tables_are_rendered_from_params(module):
    import importlib

    from ivrl_ros.nodes.cli import param_table

    docs = (REPO / "docs" / "topics.md").read_text()
    section = docs.split(f"\n### {module}\n", 1)[1].split("\n### ", 1)[0]
    assert param_table(importlib.import_module(f"ivrl_ros.nodes.{module}").PARAMS) in section


def test_a_procedural_world_with_its_obstacles_round_trips_to_the_arenas_observation():
    from sim.bridge_world import MissionObserver

    env = sim.make_env("procedural_mission", seed=2)
    policy = sim.heuristic_policy("procedural_mission")
    for _ in range(12):
        env.step(policy(env))
    w = world_of(env)
    assert w.known.any() and len(w.boxes)
    msg = bc.encode_world(3.5, w.targets, w.known, w.rescued, env.station, 2.5, w.boxes)
    ent = bc.decode_world(msg, 4)
    assert ent.stamp == 3.5 and np.array_equal(ent.known, w.known)
    np.testing.assert_allclose(ent.boxes, w.boxes, atol=1e-12)
    got = WorldState(
        w.pos, w.battery, w.alive, ent.targets, ent.known, ent.rescued, ent.station, ent.boxes
    )
    obs, avail = MissionObserver("procedural_mission").observe(got)
    np.testing.assert_allclose(obs, env.get_obs(), rtol=0, atol=1e-6)
    np.testing.assert_array_equal(avail, env.get_avail_actions())


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(ms=st.lists(marker, max_size=6), odom=st.tuples(floats, floats), pct=floats)
def test_fuzzed_input_never_breaks_the_running_bridge(rig, ms, odom, pct):
    nodes, probe, world = rig
    if world.env is None or world.episode != 50:
        world.start(_mission_states()[2], 50)
    t = world.now()
    arr = MarkerArray()
    for d in ms:
        m = Marker()
        m.ns, m.id, m.text, m.header.frame_id = d["ns"], d["id"], d["text"], d["frame"]
        m.header.stamp = bc.to_stamp(t)
        m.pose.position.x, m.pose.position.y, m.scale.x, m.scale.y = (
            d["x"],
            d["y"],
            d["sx"],
            d["sy"],
        )
        arr.markers.append(m)
    probe.publish(bc.WORLD_ENTITIES, arr)
    probe.publish("/ugv_1/odom", bc.encode_odom("ugv_1", t, *odom, 0.0, 0.0, 0.0))
    b = bc.encode_battery(t, 0.5)
    b.percentage = pct
    probe.publish("/uav_2/battery", b)
    probe.spin(0.02)
    assert not probe.logs("obs_bridge", Log.ERROR, "unexpected error")
    assert nodes.procs["obs_bridge"].poll() is None
