"""The QoS profiles of the topic contract (names, layouts and codecs are in ``contract``).

Kept apart from the codecs so that code which only packs or unpacks records (the episode
assembler, tools reading bags) imports no rclpy; every node takes its profiles from here.
"""
from __future__ import annotations

from typing import Any, Callable

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

from ivrl_ros.nodes.contract import MODES

#: weights and arena info: reliable + transient_local depth 1, a late (re)started node gets the latest
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: episode events and metrics: reliable, generous depth (bursty, must not be lost)
EVENTS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: odometry, markers, clock: reliable publishers match both reliable (RViz) and best-effort subs
VIZ_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
#: per-step data in lockstep training: reliable; deep so a busy trainer loses nothing
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


def step_qos(mode: str) -> QoSProfile:
    """QoS of per-step data: reliable in lockstep training, sensor-data QoS when free-running."""
    if mode == "lockstep":
        return LOCKSTEP_QOS
    if mode == "free":
        return qos_profile_sensor_data
    raise ValueError(f"mode must be one of {MODES}, got {mode!r}")


def publish_if_read(pub: Any, make_msg: Callable[[], Any]) -> bool:
    """Publish ``make_msg()`` only if some reader matched ``pub`` (building and publishing a
    message costs ~0.1 ms in rclpy even when nobody listens). Returns whether it published."""
    if pub.get_subscription_count() == 0:
        return False
    pub.publish(make_msg())
    return True
