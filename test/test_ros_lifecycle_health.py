"""The agent's health bookkeeping without ROS: the watchdog's trip and clear, the latency
window, and the /diagnostics value strings (the node tests run these over DDS)."""

from __future__ import annotations

import pytest

from ivrl_ros.nodes.agent_health import AgentHealth
from ivrl_ros.nodes.diagnostics import text


def test_watchdog_trips_once_after_the_timeout_and_clears_on_the_next_observation():
    h = AgentHealth(0.5, free_running=True)
    assert h.overdue(100.0) is None  # never fed since activation: not armed
    assert h.fresh(100.0) is None
    assert h.overdue(100.49) is None
    assert h.overdue(100.6) == pytest.approx(0.6)  # trips
    assert h.stale and h.watchdog_trips == 1
    assert h.overdue(105.0) is None and h.watchdog_trips == 1  # once per trip
    assert h.fresh(106.0) == pytest.approx(6.0)  # back: how long input was missing
    assert not h.stale and h.overdue(106.4) is None
    assert h.overdue(106.5) == pytest.approx(0.5) and h.watchdog_trips == 2
    h.disarm()
    assert not h.stale and h.overdue(200.0) is None  # deactivated: off until fed again


@pytest.mark.parametrize("timeout, free", [(0.5, False), (0.0, True), (-1.0, True)])
def test_watchdog_off_in_lockstep_or_without_a_timeout(timeout, free):
    h = AgentHealth(timeout, free_running=free)
    h.fresh(0.0)
    assert h.timeout == 0.0 and h.overdue(1e6) is None and h.watchdog_trips == 0


def test_latency_window_restarts_at_each_report():
    h = AgentHealth(1.0, free_running=True)
    v = h.values(0.0)
    assert (v["latency_ms_mean"], v["latency_samples"], v["obs_age_s"]) == ("n/a", 0, "n/a")
    h.fresh(1.0)
    for s in (0.001, 0.003):
        h.acted(s)
    v = h.values(1.5)
    assert v["latency_ms_mean"] == pytest.approx(2.0) and v["latency_ms_max"] == pytest.approx(3.0)
    assert (v["actions"], v["latency_samples"], v["obs_age_s"]) == (2, 2, 0.5)
    v = h.values(2.0)
    assert (v["latency_samples"], v["latency_ms_max"], v["actions"]) == (0, "n/a", 2)


def test_diagnostic_value_strings():
    assert [text(True), text(False), text(3), text(0.5), text(1 / 3), text("none")] == [
        "true",
        "false",
        "3",
        "0.5",
        "0.333333",
        "none",
    ]
