"""Needs you can watch: /arena/markers of a real arena_node process carry each live robot's needs
bar chart (the weights its agent published), the mission's targets and charging station, and a
legend; the episode frames (sim.render, the GIF) draw the same."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from scripted_team import ScriptedTeam
from std_msgs.msg import Float32MultiArray
from visualization_msgs.msg import Marker, MarkerArray

import sim
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import procs, qos, world
from ivrl_ros.nodes.probe import Probe
from sim.render import NEED_COLOURS, STATION_COLOUR, TARGET_COLOURS, need_colour, render_env

pytestmark = pytest.mark.timeout(180)
SCENARIO = "cooperative_mission"
REPO = Path(__file__).resolve().parents[1]
INFO = sim.make_env(SCENARIO).get_env_info()
NAMES, K = list(INFO["agent_names"]), int(INFO["n_needs"])


def _weights(i: int) -> np.ndarray:
    w = np.full(K, 0.1 / (K - 1), np.float32)
    w[i % K] = 0.9
    return w


def test_markers_show_needs_targets_station_and_a_legend(tmp_path):
    domain = procs.unique_domain_id(os.getpid() + 81)
    env = procs.ros_env(domain)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    nodes = procs.NodeGroup(env, tmp_path / "logs", cwd=str(REPO))
    probe = Probe("markers_test", domain_id=domain)
    try:
        team = ScriptedTeam(probe, INFO["obs_shape"], INFO["n_actions"], K)
        for i, r in enumerate(NAMES):
            team.weights[r] = _weights(i)
            team.join(r)
        markers = probe.listen(tc.ARENA_MARKERS, MarkerArray, qos.VIZ_QOS)
        steps = probe.listen(tc.ARENA_STEP, Float32MultiArray, qos.LOCKSTEP_QOS)
        nodes.start(
            "arena",
            "arena_node",
            "--ros-args",
            "-p",
            f"scenario:={SCENARIO}",
            "-p",
            "wait_for_agents:=30.0",
            "-p",
            "step_timeout:=1.0",
        )

        def bars(m: MarkerArray) -> list[Marker]:
            return [x for x in m.markers if x.ns == "needs"]

        # every live robot's K bars (a robot's first needs record reaches the arena after the
        # step it belongs to, so the bars appear from the next frame on), and a step record:
        # the arena publishes a topic only once it has a reader, and the two topics' readers
        # are discovered in no fixed order (once, under load, the bars came first)
        probe.wait_for(
            lambda: steps and markers and len(bars(markers[-1])) == K * len(NAMES),
            60,
            "needs bars of every robot and a step record",
        )
        last = markers[-1]
        assert last.markers[0].action == Marker.DELETEALL  # nothing stale lingers
        assert all(m.header.frame_id == world.FRAME for m in last.markers)
        chart = bars(last)
        for i in range(len(NAMES)):
            robot_bars = chart[i * K : (i + 1) * K]
            lengths = np.array([b.scale.y for b in robot_bars]) / world.BAR_LENGTH
            assert np.abs(lengths - _weights(i)).max() < 1e-5
            for k, b in enumerate(robot_bars):
                assert (b.color.r, b.color.g, b.color.b) == pytest.approx(need_colour(k))
        targets = [m for m in last.markers if m.ns == "targets"]
        assert len(targets) == sim.make_env(SCENARIO).mission.n_targets
        known = {tuple(round(c, 3) for c in v) for v in TARGET_COLOURS.values()}
        assert {
            (round(t.color.r, 3), round(t.color.g, 3), round(t.color.b, 3)) for t in targets
        } <= known
        station = [m for m in last.markers if m.ns == "station"]
        assert len(station) == 1
        assert (station[0].color.r, station[0].color.g, station[0].color.b) == pytest.approx(
            STATION_COLOUR
        )
        legend = {m.text for m in last.markers if m.ns == "legend"}
        assert {f"need {n}" for n in INFO["need_names"]} | {
            "target unknown",
            "target discovered",
            "target rescued",
            "charging station",
        } <= legend
    finally:
        nodes.stop_all()
        probe.close()


def test_frames_draw_the_needs_bars_and_the_legend():
    env = sim.make_env(SCENARIO, seed=0)
    env.reset(seed=0)
    plain = render_env(env)
    w = np.stack([_weights(i) for i in range(env.n_agents)])
    frame = render_env(env, needs=w)
    assert frame.shape[0] > plain.shape[0] and frame.shape[1] == plain.shape[1]  # legend band
    colours = {tuple(c) for c in frame.reshape(-1, 3).tolist()}
    for k in range(K):
        assert tuple(round(255 * x) for x in NEED_COLOURS[k]) in colours
    assert (frame[: plain.shape[0]] != plain).any()  # the bars themselves, on the arena


def test_procedural_mission_markers_follow_the_station_drawn_each_episode(tmp_path):
    """procedural_mission draws station, obstacles and targets per episode: the markers of a
    real arena_node show each episode's station and obstacles where the env has them."""
    scenario, seed = "procedural_mission", 3
    info = sim.make_env(scenario).get_env_info()
    expected = []  # per episode: (station, obstacle centres), as the arena's env draws them
    env = sim.make_env(scenario, seed=seed)
    for e in range(2):
        env.reset(seed=sim.episode_seed(seed, e))
        boxes = env.snapshot().boxes
        centres = {(round((b[0] + b[2]) / 2, 3), round((b[1] + b[3]) / 2, 3)) for b in boxes}
        expected.append((tuple(np.round(env.station, 3)), centres))
    assert expected[0][0] != expected[1][0]  # the seed draws two different stations
    domain = procs.unique_domain_id(os.getpid() + 82)
    penv = procs.ros_env(domain)
    penv["PYTHONPATH"] = str(REPO) + os.pathsep + penv.get("PYTHONPATH", "")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    nodes = procs.NodeGroup(penv, tmp_path / "logs", cwd=str(REPO))
    probe = Probe("procedural_markers_test", domain_id=domain)
    seen: dict[tuple, set] = {}  # station shown -> obstacle centres shown with it

    def on_markers(m: MarkerArray) -> None:
        station = [x for x in m.markers if x.ns == "station"]
        if len(station) == 1:
            at = (round(station[0].pose.position.x, 3), round(station[0].pose.position.y, 3))
            seen.setdefault(at, set()).update(
                (round(x.pose.position.x, 3), round(x.pose.position.y, 3))
                for x in m.markers
                if x.ns == "obstacles"
            )

    try:
        team = ScriptedTeam(probe, info["obs_shape"], info["n_actions"], int(info["n_needs"]))
        for r in info["agent_names"]:
            team.join(r)
        probe.listen(tc.ARENA_MARKERS, MarkerArray, qos.VIZ_QOS, on_markers)
        nodes.start(
            "arena",
            "arena_node",
            "--ros-args",
            "-p",
            f"scenario:={scenario}",
            "-p",
            f"seed:={seed}",
            "-p",
            "episodes:=2",
            "-p",
            "wait_for_agents:=30.0",
            "-p",
            "step_timeout:=1.0",
        )
        probe.wait_for(
            lambda: all(station in seen for station, _ in expected),
            90,
            "markers of both episodes' stations",
        )
        assert set(seen) <= {station for station, _ in expected}  # never the config's station
        for station, centres in expected:
            assert seen[station] == centres  # that episode's obstacles, drawn with its station
    finally:
        nodes.stop_all()
        probe.close()
