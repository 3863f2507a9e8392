"""arena_node in free-running mode as a real process: its step rate, the answering robots'
actions applied, a silent robot's fallback. A module of its own, so that no lockstep arena of
another test runs beside the one whose rate it measures."""

from __future__ import annotations

import time

import numpy as np
import pytest
from rcl_interfaces.msg import Log
from std_msgs.msg import Float32MultiArray
from test_ros_arena import NAMES, FakeTeam, _steps, make_rig

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos

pytestmark = pytest.mark.timeout(240)


def test_free_running_mode_steps_at_its_control_rate(tmp_path):
    nodes2, probe2 = make_rig(tmp_path, 57)
    try:
        team2 = FakeTeam(probe2, mode="free")
        for r in NAMES:
            team2.join(r)
        team2.silent.add("uav_4")
        st2 = probe2.listen(tc.ARENA_STEP, Float32MultiArray, qos.step_qos("free"))
        nodes2.start(
            "arena",
            "arena_node",
            "--ros-args",
            "-p",
            "mode:=free",
            "-p",
            "control_rate:=40.0",
            "-p",
            "wait_for_agents:=10.0",
        )
        probe2.wait_for(lambda: len(st2) > 0, 60, "free-running steps")
        n0, t0 = len(st2), time.monotonic()
        probe2.wait_for(lambda: len(st2) >= n0 + 60, 30, "60 free-running steps")
        rate = (len(st2) - n0) / (time.monotonic() - t0)
        assert 20 < rate < 60, rate
        recs = _steps(st2, n0)
        used = np.mean([not r.fallback[:4].any() for r in recs])
        assert used > 0.8, used  # the answering robots' actions are applied
        assert all(r.fallback[4] or r.actions[4] == 0 for r in recs)  # silent: stop (or dead)
        probe2.wait_for(
            lambda: probe2.logs("arena", Log.WARN, "no recent action from uav_4"),
            10,
            "free-running fallback warning",
        )
    finally:
        nodes2.stop_all()
        probe2.close()
