"""The QoS profiles of the topic contract (names, layouts and codecs are in ``contract``).

Kept apart from the codecs so that code which only packs or unpacks records (the episode
assembler, tools reading bags) imports no rclpy; every node takes its profiles from here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from ivrl_ros.nodes.contract import MODES

#: weights and arena info: reliable + transient_local depth 1, a late (re)started node gets the latest
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: episode events and metrics, read: reliable, generous depth (bursty, must not be lost); volatile,
#: so a restarted trainer or agent is not handed old episodes' events
EVENTS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: episode events and metrics, written (and read by the team's report): the writer keeps its last
#: 100 for readers that ask (transient_local), so a reader that discovery matched late (seconds
#: on a loaded machine, after the trainer's first updates) still gets them; EVENTS_QOS readers match
EVENTS_HISTORY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: odometry, markers, clock: reliable publishers match both reliable (RViz) and best-effort subs
VIZ_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: per-step data in lockstep training: reliable; deep so a busy trainer loses nothing
LOCKSTEP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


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


# ---------------------------------------------------------------------------------------------
# QoS <-> rosbag2 metadata (offered_qos_profiles entries, metadata version 9)
# ---------------------------------------------------------------------------------------------
def _duration(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def to_bag_dict(profile: QoSProfile) -> dict[str, Any]:
    """A QoS profile as rosbag2 writes it in ``offered_qos_profiles``."""
    name = lambda policy: policy.name.lower()
    return {
        "history": name(profile.history),
        "depth": int(profile.depth),
        "reliability": name(profile.reliability),
        "durability": name(profile.durability),
        "deadline": _duration(profile.deadline.nanoseconds),
        "lifespan": _duration(profile.lifespan.nanoseconds),
        "liveliness": name(profile.liveliness),
        "liveliness_lease_duration": _duration(profile.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def from_bag_dicts(
    offered: list[dict[str, Any]], depth: int = 1000, latched_depth: int = 1
) -> QoSProfile:
    """The profile to publish (replay) or subscribe (record) a topic with, given what its
    publishers offered: reliable / transient_local only if all of them were (rosbag2's rule);
    keep last ``depth`` (``latched_depth`` for transient_local: 1 for a writer, so a late reader
    gets only the latest, as from the original; more for a reader, so a burst is not lost)."""

    def all_are(key: str, value: str) -> bool:
        return bool(offered) and all(str(o.get(key, "")).lower() == value for o in offered)

    latched = all_are("durability", "transient_local")
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=latched_depth if latched else depth,
        reliability=(
            ReliabilityPolicy.RELIABLE
            if all_are("reliability", "reliable")
            else ReliabilityPolicy.BEST_EFFORT
        ),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE),
    )
