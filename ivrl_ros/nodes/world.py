"""Odometry and RViz markers of a ``sim`` env (the arena node's visual outputs).

Adapter over the env's public read-only ``env.snapshot()`` (positions, alive flags, radii,
obstacle boxes, mission targets) and, in a mission, ``env.station``, all read at every call, so
a scenario that draws its world per episode (``procedural_mission``) is drawn as it is; velocities are finite differences between published steps.
Needs weights (the robots' ``needs`` records, given by the arena node) are drawn as a bar chart
beside each live robot, in ``sim.render``'s colours, with a legend beside the arena; so are the
mission's targets (unknown / discovered / rescued) and charging station. Every array starts with
a DELETEALL marker, so markers of what vanished (a dead opponent, a robot's bars) do not linger.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sim.render import STATION_COLOUR, TARGET_COLOURS, need_colour

if TYPE_CHECKING:
    from builtin_interfaces.msg import Time
    from nav_msgs.msg import Odometry
    from visualization_msgs.msg import MarkerArray

    from sim.scenarios.base import ArenaEnv

FRAME = "world"
BAR_LENGTH = 2.0  # m, a needs bar at weight 1
BAR_WIDTH = 0.3  # m


class WorldView:
    """Builds the team's ``nav_msgs/Odometry`` and a ``MarkerArray`` of the world from an env."""

    def __init__(self, env: ArenaEnv) -> None:
        self.env = env
        info = env.get_env_info()
        self.names = list(info["agent_names"])
        self.kinds = list(info["agent_kinds"])
        self.need_names = list(info["need_names"])
        self.prev: np.ndarray | None = None
        self.needs: dict[int, np.ndarray] = {}  # robot index -> its latest needs weights

    def reset(self) -> None:
        """New episode: the next odometry reports zero velocity; no needs weights yet."""
        self.prev = None
        self.needs.clear()

    def set_needs(self, robot: int, weights: np.ndarray) -> None:
        """Robot ``robot``'s latest needs weights (K,), drawn by :meth:`markers`."""
        self.needs[robot] = np.asarray(weights, np.float32).copy()

    def odometry(self, stamp: Time, dt: float) -> list[Odometry]:
        """One ``nav_msgs/Odometry`` per team robot (``<name>/base_link`` in ``world``); the
        velocity is the position change since the last call over ``dt`` seconds."""
        from nav_msgs.msg import Odometry

        snap = self.env.snapshot()
        pos = snap.pos[: snap.n_agents]
        vel = np.zeros_like(pos) if self.prev is None or dt <= 0 else (pos - self.prev) / dt
        self.prev = pos.copy()
        out = []
        for i, name in enumerate(self.names):
            m = Odometry()
            m.header.stamp = stamp
            m.header.frame_id = FRAME
            m.child_frame_id = f"{name}/base_link"
            m.pose.pose.position.x = float(pos[i, 0])
            m.pose.pose.position.y = float(pos[i, 1])
            m.pose.pose.position.z = 0.0 if self.kinds[i] == "ugv" else 1.0
            m.pose.pose.orientation.w = 1.0
            m.twist.twist.linear.x = float(vel[i, 0])
            m.twist.twist.linear.y = float(vel[i, 1])
            out.append(m)
        return out

    def markers(self, stamp: Time) -> MarkerArray:
        """``visualization_msgs/MarkerArray``: obstacles, team robots (grey when dead) with name
        labels, needs bar charts of the live robots, live opponents, mission targets and the
        charging station, and a legend (text in each symbol's colour)."""
        from visualization_msgs.msg import Marker, MarkerArray

        snap = self.env.snapshot()
        n = snap.n_agents
        arr = MarkerArray()
        clear = Marker()
        clear.header.stamp, clear.header.frame_id, clear.action = stamp, FRAME, Marker.DELETEALL
        arr.markers.append(clear)
        mid = 0

        def marker(ns, mtype, x, y, sx, sy, sz, rgba, z=0.0):
            nonlocal mid
            m = Marker()
            m.header.stamp = stamp
            m.header.frame_id = FRAME
            m.ns, m.id, m.type, m.action = ns, mid, mtype, Marker.ADD
            mid += 1
            m.pose.position.x, m.pose.position.y, m.pose.position.z = float(x), float(y), z
            m.pose.orientation.w = 1.0
            m.scale.x, m.scale.y, m.scale.z = float(sx), float(sy), float(sz)
            m.color.r, m.color.g, m.color.b, m.color.a = rgba
            arr.markers.append(m)
            return m

        for x0, y0, x1, y1 in snap.boxes:
            marker(
                "obstacles",
                Marker.CUBE,
                (x0 + x1) / 2,
                (y0 + y1) / 2,
                x1 - x0,
                y1 - y0,
                1.0,
                (0.4, 0.4, 0.4, 1.0),
                z=0.5,
            )
        radii = snap.radius
        for i, (p, a) in enumerate(zip(snap.pos[:n], snap.alive[:n])):
            d = 2 * float(radii[i])
            uav = self.kinds[i] == "uav"
            rgba = (
                ((0.2, 0.6, 1.0, 1.0) if uav else (0.1, 0.8, 0.2, 1.0))
                if a
                else (0.3, 0.3, 0.3, 0.5)
            )
            marker(
                "team",
                Marker.SPHERE if uav else Marker.CYLINDER,
                p[0],
                p[1],
                d,
                d,
                0.5,
                rgba,
                z=1.0 if uav else 0.25,
            )
            t = marker(
                "labels",
                Marker.TEXT_VIEW_FACING,
                p[0],
                p[1],
                0,
                0,
                0.6,
                (1.0, 1.0, 1.0, 1.0),
                z=1.8,
            )
            t.text = self.names[i]
            w = self.needs.get(i)
            if a and w is not None:  # bars along +y from beside the robot, side by side in x
                K, top = len(w), p[1] + float(radii[i]) + 0.2
                for k, wk in enumerate(np.clip(w, 0.0, 1.0)):
                    length = max(float(wk) * BAR_LENGTH, 0.02)
                    marker(
                        "needs",
                        Marker.CUBE,
                        p[0] + (k - (K - 1) / 2) * BAR_WIDTH,
                        top + length / 2,
                        BAR_WIDTH * 0.9,
                        length,
                        0.05,
                        (*need_colour(k), 1.0),
                        z=2.0,
                    )
        for j, (p, a) in enumerate(zip(snap.pos[n:], snap.alive[n:])):
            if not a:
                continue
            d = 2 * float(radii[n + j])
            marker("enemies", Marker.CYLINDER, p[0], p[1], d, d, 0.5, (0.9, 0.1, 0.1, 1.0), z=0.25)
        mission = getattr(self.env, "mission", None)
        legend = [(f"need {name}", need_colour(k)) for k, name in enumerate(self.need_names)]
        if mission is not None:
            sr = 2 * float(mission.station_radius)
            marker(
                "station",
                Marker.CYLINDER,
                *self.env.station,  # this episode's (drawn per episode in procedural_mission)
                sr,
                sr,
                0.05,
                (*STATION_COLOUR, 0.4),
                z=0.02,
            )
            for j, tp in enumerate(snap.targets):
                state = (
                    "rescued"
                    if snap.target_rescued[j]
                    else "discovered"
                    if snap.target_known[j]
                    else "unknown"
                )
                marker(
                    "targets",
                    Marker.SPHERE,
                    tp[0],
                    tp[1],
                    1.2,
                    1.2,
                    1.2,
                    (*TARGET_COLOURS[state], 0.35 if state == "unknown" else 1.0),
                    z=0.6,
                )
            legend += [(f"target {s}", c) for s, c in TARGET_COLOURS.items()]
            legend.append(("charging station", STATION_COLOUR))
        width, height = snap.size
        for row, (text, colour) in enumerate(legend):  # beside the arena's right edge
            t = marker(
                "legend",
                Marker.TEXT_VIEW_FACING,
                width + 2.5,
                height - 0.8 * row - 0.5,
                0,
                0,
                0.6,
                (*colour, 1.0),
                z=0.0,
            )
            t.text = text
        return arr
