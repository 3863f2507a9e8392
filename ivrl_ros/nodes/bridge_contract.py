"""The robot-side topic contract of ``obs_bridge``, ``standin_base`` and ``standin_referee``:
names and codecs of standard messages (no rclpy), documented in docs/topics.md.

- ``<robot>/odom`` (``nav_msgs/Odometry``): pose in the ``world`` frame (x east, y north, m),
  heading as a yaw quaternion, twist in ``<robot>/base_link`` (linear.x forward, angular.z);
- ``<robot>/battery`` (``sensor_msgs/BatteryState``): ``percentage`` on 0..1 (ROS's range) is
  the mission's battery fraction; 0 means the robot is dead;
- ``/world/entities`` (``visualization_msgs/MarkerArray``): the team's perceived world, one full
  snapshot per message: ``ns`` is the entity kind (``target``, ``station``, ``obstacle``), ``id``
  the entity id (target j = action ``6 + j``; station 0; obstacles 0..), ``pose.position`` its
  centre, ``scale`` its size (obstacle: x, y = width, height; station: x = diameter), and for a
  target ``text`` its status (``known`` or ``rescued``; a target not listed is undiscovered);
- ``<robot>/initialpose`` (``geometry_msgs/PoseWithCovarianceStamped``): where a stand-in base is
  put at an episode's start (the stand-in's reset; a real robot is driven there instead).

Every decoder raises :class:`ContractError` with a specific message. :class:`StampCheck` rejects
out-of-order, stale and future stamps per topic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ivrl_ros.nodes.contract import ContractError

BATTERY = "battery"  # <robot>/battery   sensor_msgs/BatteryState      referee (or robot) -> bridge
INITIAL_POSE = "initialpose"  # <robot>/initialpose  PoseWithCovarianceStamped  referee -> base
WORLD_ENTITIES = "/world/entities"  # visualization_msgs/MarkerArray  referee (perception) -> bridge
FRAME = "world"
ENTITY_KINDS = ("target", "station", "obstacle")
TARGET_STATUS = ("known", "rescued")


def stamp_seconds(stamp) -> float:
    """A ``builtin_interfaces/Time`` as float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def to_stamp(seconds: float):
    """Float seconds as a ``builtin_interfaces/Time``."""
    from builtin_interfaces.msg import Time

    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _finite(values, what: str) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ContractError(f"{what}: non-finite values (NaN/inf) in {[float(v) for v in values]}")


def _frame(header, what: str) -> None:
    if header.frame_id != FRAME:
        raise ContractError(f"{what}: frame_id {header.frame_id!r}, expected {FRAME!r}")


# -- odometry ---------------------------------------------------------------------------------
def encode_odom(robot: str, t: float, x: float, y: float, heading: float, vx: float, vy: float):
    """``<robot>/odom`` at time ``t`` (s): world pose, body-frame twist."""
    from nav_msgs.msg import Odometry

    m = Odometry()
    m.header.stamp, m.header.frame_id = to_stamp(t), FRAME
    m.child_frame_id = f"{robot}/base_link"
    m.pose.pose.position.x, m.pose.pose.position.y = float(x), float(y)
    m.pose.pose.orientation.z = math.sin(heading / 2.0)
    m.pose.pose.orientation.w = math.cos(heading / 2.0)
    c, s = math.cos(heading), math.sin(heading)
    m.twist.twist.linear.x = float(vx * c + vy * s)
    m.twist.twist.linear.y = float(-vx * s + vy * c)
    return m


@dataclass(frozen=True)
class Pose2D:
    """A robot's odometry: stamp (s), world position (m), speed (m/s)."""

    stamp: float
    x: float
    y: float
    speed: float


def decode_odom(msg, size: tuple[float, float], margin: float = 1.0) -> Pose2D:
    """Check and unpack ``<robot>/odom``: world frame, finite, inside the world (+- margin)."""
    _frame(msg.header, "odometry")
    p, tw = msg.pose.pose.position, msg.twist.twist.linear
    _finite((p.x, p.y, p.z, tw.x, tw.y, tw.z), "odometry pose/twist")
    w, h = size
    if not (-margin <= p.x <= w + margin and -margin <= p.y <= h + margin):
        raise ContractError(
            f"odometry: position ({p.x:.2f}, {p.y:.2f}) outside the world 0..{w:g} x 0..{h:g} m"
        )
    speed = math.hypot(tw.x, tw.y)
    if not math.isfinite(speed):  # finite components can still overflow (1e308, 1e308)
        raise ContractError(f"odometry: speed of twist ({tw.x:g}, {tw.y:g}) is not finite")
    return Pose2D(stamp_seconds(msg.header.stamp), p.x, p.y, speed)


# -- battery ----------------------------------------------------------------------------------
def encode_battery(t: float, fraction: float):
    """``<robot>/battery``: ``percentage`` = fraction of capacity (0..1)."""
    from sensor_msgs.msg import BatteryState

    m = BatteryState()
    m.header.stamp = to_stamp(t)
    m.percentage = float(fraction)
    m.present = True
    m.power_supply_status = BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
    for name in ("voltage", "temperature", "current", "charge", "capacity", "design_capacity"):
        setattr(m, name, float("nan"))  # unmeasured, as sensor_msgs/BatteryState asks
    return m


def decode_battery(msg) -> tuple[float, float]:
    """(stamp s, fraction) of ``<robot>/battery``; percentage must be finite in 0..1."""
    pct = msg.percentage
    if not math.isfinite(pct) or not 0.0 <= pct <= 1.0:
        raise ContractError(f"battery: percentage {pct} is not a fraction in 0..1")
    return stamp_seconds(msg.header.stamp), float(pct)


# -- the perceived world ----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Entities:
    """A decoded ``/world/entities`` snapshot."""

    stamp: float
    targets: np.ndarray  # (T, 2), zeros where undiscovered
    known: np.ndarray  # (T,) bool
    rescued: np.ndarray  # (T,) bool
    station: np.ndarray | None  # (2,) or None (not in the message)
    boxes: np.ndarray | None  # (B, 4) or None (no obstacle markers)


def encode_world(
    t: float,
    targets: np.ndarray,
    known: np.ndarray,
    rescued: np.ndarray,
    station: np.ndarray | None,
    station_radius: float,
    boxes: np.ndarray | None = None,
):
    """``/world/entities`` at time ``t``: the known targets with their status, the station and
    (optional) the obstacle boxes (xmin, ymin, xmax, ymax)."""
    from visualization_msgs.msg import Marker, MarkerArray

    arr, stamp = MarkerArray(), to_stamp(t)

    def add(ns: str, mid: int, mtype: int, x: float, y: float, sx: float, sy: float) -> Marker:
        m = Marker()
        m.header.stamp, m.header.frame_id = stamp, FRAME
        m.ns, m.id, m.type, m.action = ns, int(mid), mtype, Marker.ADD
        m.pose.position.x, m.pose.position.y = float(x), float(y)
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = float(sx), float(sy), 0.1
        m.color.a = 1.0
        arr.markers.append(m)
        return m

    for j in np.flatnonzero(known):
        m = add("target", j, Marker.SPHERE, *targets[j], 0.8, 0.8)
        m.text = "rescued" if rescued[j] else "known"
    if station is not None:
        d = 2.0 * station_radius
        add("station", 0, Marker.CYLINDER, *station, d, d)
    for k, (x0, y0, x1, y1) in enumerate([] if boxes is None else np.asarray(boxes).tolist()):
        add("obstacle", k, Marker.CUBE, (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0)
    return arr


def decode_world(msg, n_targets: int) -> Entities:
    """Check and unpack ``/world/entities`` (the whole message, or ContractError)."""
    if not msg.markers:
        raise ContractError("world entities: empty MarkerArray (no stamp, no station)")
    stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in msg.markers}
    if len(stamps) > 1:
        raise ContractError(f"world entities: {len(stamps)} different stamps in one snapshot")
    targets = np.zeros((n_targets, 2))
    known = np.zeros(n_targets, dtype=bool)
    rescued = np.zeros(n_targets, dtype=bool)
    station, boxes, seen = None, [], set()
    for m in msg.markers:
        _frame(m.header, f"world entity {m.ns}/{m.id}")
        if m.ns not in ENTITY_KINDS:
            raise ContractError(
                f"world entities: unknown entity kind {m.ns!r} (id {m.id}); known: "
                f"{', '.join(ENTITY_KINDS)}"
            )
        if (m.ns, m.id) in seen:
            raise ContractError(f"world entities: {m.ns} id {m.id} listed twice")
        seen.add((m.ns, m.id))
        p, s = m.pose.position, m.scale
        _finite((p.x, p.y, s.x, s.y), f"world entity {m.ns}/{m.id} pose/scale")
        if m.ns == "target":
            if not 0 <= m.id < n_targets:
                raise ContractError(
                    f"world entities: unknown target id {m.id} (the scenario has targets "
                    f"0..{n_targets - 1})"
                )
            if m.text not in TARGET_STATUS:
                raise ContractError(
                    f"world entities: target {m.id} status {m.text!r}, expected one of "
                    f"{', '.join(TARGET_STATUS)}"
                )
            targets[m.id] = (p.x, p.y)
            known[m.id], rescued[m.id] = True, m.text == "rescued"
        elif m.ns == "station":
            if m.id != 0:
                raise ContractError(f"world entities: unknown station id {m.id} (only 0)")
            station = np.array([p.x, p.y])
        else:
            if not (s.x > 0 and s.y > 0):
                raise ContractError(f"world entities: obstacle {m.id} of size {s.x} x {s.y}")
            box = (p.x - s.x / 2, p.y - s.y / 2, p.x + s.x / 2, p.y + s.y / 2)
            if not (box[2] > box[0] and box[3] > box[1]):  # a size lost to a huge position
                raise ContractError(
                    f"world entities: obstacle {m.id} at ({p.x}, {p.y}) has no extent"
                )
            boxes.append(box)
    b = np.array(boxes, dtype=np.float64).reshape(-1, 4) if boxes else None
    t = msg.markers[0].header.stamp
    return Entities(stamp_seconds(t), targets, known, rescued, station, b)


# -- initial pose (stand-in reset) ------------------------------------------------------------
def encode_initial_pose(t: float, x: float, y: float):
    """``<robot>/initialpose`` at time ``t``."""
    from geometry_msgs.msg import PoseWithCovarianceStamped

    m = PoseWithCovarianceStamped()
    m.header.stamp, m.header.frame_id = to_stamp(t), FRAME
    m.pose.pose.position.x, m.pose.pose.position.y = float(x), float(y)
    m.pose.pose.orientation.w = 1.0
    return m


def decode_initial_pose(msg, size: tuple[float, float]) -> tuple[float, float, float]:
    """(x, y, heading) of ``<robot>/initialpose``, inside the world."""
    _frame(msg.header, "initial pose")
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    _finite((p.x, p.y, q.z, q.w), "initial pose")
    if not (0 <= p.x <= size[0] and 0 <= p.y <= size[1]):
        raise ContractError(f"initial pose ({p.x:.2f}, {p.y:.2f}) outside the world")
    return p.x, p.y, 2.0 * math.atan2(q.z, q.w)


class StampCheck:
    """Per-topic stamp checks: not older than the last accepted (out of order), not older than
    ``max_age`` s (stale), not more than ``max_future`` s ahead of the receiver's clock."""

    def __init__(self, max_age: float, max_future: float) -> None:
        self.max_age, self.max_future = float(max_age), float(max_future)
        self.last: dict[str, float] = {}

    def check(self, topic: str, stamp: float, now: float) -> None:
        """Raise ContractError for a bad stamp; else remember it as ``topic``'s latest."""
        if now - stamp > self.max_age:
            raise ContractError(
                f"stale: stamp {now - stamp:.3f} s old (max_age {self.max_age:g} s)"
            )
        last = self.last.get(topic)
        if last is not None and stamp < last:
            raise ContractError(
                f"stamp {stamp:.3f} is {last - stamp:.3f} s older than the last accepted "
                "(out of order)"
            )
        if stamp - now > self.max_future:
            raise ContractError(
                f"stamp {stamp - now:.3f} s in the future (max_future {self.max_future:g} s; "
                "are the clocks synchronised?)"
            )
        self.last[topic] = stamp
