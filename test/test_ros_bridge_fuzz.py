"""The robot-side decoders under fuzzed input: any Odometry, BatteryState, MarkerArray or initial
pose either decodes to finite values inside their contract or raises ContractError (never
anything else), and stamps are checked per topic."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from sensor_msgs.msg import BatteryState
from visualization_msgs.msg import Marker, MarkerArray

from ivrl_ros.nodes import bridge_contract as bc
from ivrl_ros.nodes.contract import ContractError

SIZE = (32.0, 32.0)
floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(-40.0, 40.0),
)
stamps = st.tuples(st.integers(0, 2**31 - 1), st.integers(0, 999_999_999))
frames = st.sampled_from(["world", "map", "", "odom"])


@settings(max_examples=300, deadline=None)
@given(x=floats, y=floats, vx=floats, vy=floats, z=floats, stamp=stamps, frame=frames)
def test_fuzzed_odometry(x, y, vx, vy, z, stamp, frame):
    m = Odometry()
    m.header.frame_id = frame
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z = x, y, z
    m.twist.twist.linear.x, m.twist.twist.linear.y = vx, vy
    try:
        p = bc.decode_odom(m, SIZE)
    except ContractError as e:
        assert str(e).startswith("odometry")
        return
    assert frame == "world" and all(math.isfinite(v) for v in (p.x, p.y, p.speed, p.stamp))
    assert -1.0 <= p.x <= 33.0 and -1.0 <= p.y <= 33.0


@settings(max_examples=200, deadline=None)
@given(pct=floats, stamp=stamps)
def test_fuzzed_battery(pct, stamp):
    m = BatteryState()
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.percentage = pct
    try:
        t, f = bc.decode_battery(m)
    except ContractError as e:
        assert "battery: percentage" in str(e)
        return
    assert 0.0 <= f <= 1.0 and math.isfinite(t)


marker = st.fixed_dictionaries(
    {
        "ns": st.sampled_from(["target", "station", "obstacle", "enemy", ""]),
        "id": st.integers(-(2**31), 2**31 - 1) | st.integers(-1, 5),
        "text": st.sampled_from(["known", "rescued", "found", ""]),
        "x": floats,
        "y": floats,
        "sx": floats,
        "sy": floats,
        "frame": frames,
        "stamp": st.sampled_from([(5, 0), (5, 1)]),
    }
)


@settings(max_examples=400, deadline=None)
@given(ms=st.lists(marker, max_size=8))
def test_fuzzed_world_entities(ms):
    arr = MarkerArray()
    for d in ms:
        m = Marker()
        m.ns, m.id, m.text = d["ns"], d["id"], d["text"]
        m.header.frame_id = d["frame"]
        m.header.stamp.sec, m.header.stamp.nanosec = d["stamp"]
        m.pose.position.x, m.pose.position.y = d["x"], d["y"]
        m.scale.x, m.scale.y = d["sx"], d["sy"]
        arr.markers.append(m)
    try:
        ent = bc.decode_world(arr, 4)
    except ContractError as e:
        assert str(e).startswith("world entit")
        return
    assert ent.targets.shape == (4, 2) and np.isfinite(ent.targets).all()
    assert not (ent.rescued & ~ent.known).any()
    assert ent.boxes is None or (
        np.isfinite(ent.boxes).all() and (ent.boxes[:, 2:] > ent.boxes[:, :2]).all()
    )
    assert ent.station is None or np.isfinite(ent.station).all()


@settings(max_examples=200, deadline=None)
@given(x=floats, y=floats, qz=floats, qw=floats, frame=frames)
def test_fuzzed_initial_pose(x, y, qz, qw, frame):
    m = bc.encode_initial_pose(1.0, 0.0, 0.0)
    m.header.frame_id = frame
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    m.pose.pose.orientation.z, m.pose.pose.orientation.w = qz, qw
    try:
        px, py, h = bc.decode_initial_pose(m, SIZE)
    except ContractError as e:
        assert str(e).startswith("initial pose")
        return
    assert 0 <= px <= 32 and 0 <= py <= 32 and math.isfinite(h)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-5.0, 5.0), min_size=1, max_size=20))
def test_stamp_check_accepts_only_fresh_in_order_stamps(offsets):
    check, now, accepted = bc.StampCheck(max_age=1.0, max_future=0.5), 100.0, []
    for off in offsets:
        try:
            check.check("/t", now + off, now)
        except ContractError:
            continue
        accepted.append(now + off)
    assert accepted == sorted(accepted)
    assert all(now - 1.0 <= t <= now + 0.5 for t in accepted)


def test_codecs_round_trip():
    m = bc.encode_odom("ugv_0", 12.25, 3.0, 4.0, math.pi / 2, 0.0, 2.0)
    p = bc.decode_odom(m, SIZE)
    assert (p.stamp, p.x, p.y) == (12.25, 3.0, 4.0) and p.speed == pytest.approx(2.0)
    assert m.twist.twist.linear.x == pytest.approx(2.0)  # body frame: forward
    assert bc.decode_battery(bc.encode_battery(7.5, 0.25)) == (7.5, 0.25)
    x, y, h = bc.decode_initial_pose(bc.encode_initial_pose(1.0, 5.0, 6.0), SIZE)
    assert (x, y, h) == (5.0, 6.0, 0.0)
