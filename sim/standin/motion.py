"""Stand-in motion models of a robot base, on continuous time (not the arena's physics).

- UGV: a differential drive (unicycle): it can only drive along its heading, turns at most
  ``max_turn_rate`` and changes speed by at most ``max_accel``; a world-frame velocity setpoint
  (what ``agent_node`` publishes on ``cmd_vel``) is tracked by turning toward it and driving at
  ``|v| cos(heading error)`` (never backwards).
- UAV: holonomic with a first-order velocity lag ``tau`` (and the same acceleration limit).

Both stop at the walls; a UGV also stops at the obstacles (inflated by its radius), and its
go-to-target behaviour (the mission's "go to target j" actions, which have no ``cmd_vel``) turns
by 0, +-45, +-90 degrees round an obstacle ahead, as the arena's ground robots do.
Commands take effect ``latency`` seconds after they are given; odometry adds Gaussian noise.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from sim.actions import move_direction

_STEER = (0.0, math.pi / 4, -math.pi / 4, math.pi / 2, -math.pi / 2)
MAX_SUBSTEP = 0.02  # s of robot time per integration step


@dataclass(frozen=True)
class BaseParams:
    """Limits and imperfections of one stand-in base (SI units, robot time)."""

    kind: str  # 'ugv' (differential drive) or 'uav' (velocity lag)
    max_speed: float  # m/s
    radius: float  # m
    max_accel: float = 4.0  # m/s^2
    max_turn_rate: float = 3.0  # rad/s (ugv)
    tau: float = 0.25  # s, velocity time constant (uav)
    latency: float = 0.0  # s from a command to its effect
    cmd_timeout: float = 1.0  # s without a command: stop
    pos_noise: float = 0.0  # m, std of the odometry position noise
    heading_noise: float = 0.0  # rad, std of the odometry heading noise

    def __post_init__(self) -> None:
        if self.kind not in ("ugv", "uav"):
            raise ValueError(f"base kind must be 'ugv' or 'uav', got {self.kind!r}")
        for name in ("max_speed", "radius", "max_accel", "max_turn_rate", "tau", "cmd_timeout"):
            if not getattr(self, name) > 0:
                raise ValueError(f"base {name} must be > 0, got {getattr(self, name)}")
        for name in ("latency", "pos_noise", "heading_noise"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"base {name} must be >= 0, got {getattr(self, name)}")


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def track(
    p: BaseParams,
    state: tuple[float, float, float, float],
    target: tuple[float, float],
    h: float,
) -> tuple[float, float, float, float, float]:
    """``h`` s of a base's velocity dynamics toward a world-frame ``target`` velocity (m/s), from
    ``state`` (vx, vy, forward speed, heading). Returns (vx, vy, forward speed, turn rate,
    heading); a UAV's heading and forward speed are carried through unchanged. The stand-in
    bases and the arena's ``robustness.base_motion`` both move by this."""
    vx, vy, v, heading = state
    tvx, tvy = target
    dv = p.max_accel * h
    if p.kind == "uav":
        k = 1.0 - math.exp(-h / p.tau)
        ax, ay = (tvx - vx) * k, (tvy - vy) * k
        n = math.hypot(ax, ay)
        if n > dv:
            ax, ay = ax * dv / n, ay * dv / n
        return vx + ax, vy + ay, v, 0.0, heading
    speed = math.hypot(tvx, tvy)
    if speed > 1e-9:
        err = _wrap(math.atan2(tvy, tvx) - heading)
        w = max(-p.max_turn_rate, min(p.max_turn_rate, err / max(h, 0.1)))
        want = speed * max(0.0, math.cos(err))
    else:
        w, want = 0.0, 0.0
    v += max(-dv, min(dv, want - v))
    heading = _wrap(heading + w * h)
    return v * math.cos(heading), v * math.sin(heading), v, w, heading


class StandinBase:
    """One robot base: pose (x, y, heading), velocity, delayed commands, walls and obstacles."""

    def __init__(
        self,
        params: BaseParams,
        size: tuple[float, float],
        boxes: np.ndarray | None = None,
        seed: int | None = None,
    ) -> None:
        self.p = params
        self.size = (float(size[0]), float(size[1]))
        self.set_obstacles(boxes)
        self.rng = np.random.default_rng(seed)
        self.t = 0.0  # robot time, s
        self.x = self.y = self.heading = 0.0
        self.vx = self.vy = 0.0  # world frame
        self.v = self.w = 0.0  # ugv: forward speed, turn rate
        self.pending: deque = deque()  # (time it takes effect, kind, value)
        self.setpoint = (0.0, 0.0)
        self.goal: tuple[float, float] | None = None
        self.last_cmd = -math.inf
        self.navigating = False  # following a goal given by take_goal (cmd_vel held meanwhile)
        self.latest_cmd_vel = (0.0, 0.0)
        self.awaiting: int | None = None  # a go-to target not in the base's world yet
        self.awaited = 0  # go-to actions that came before their target (count)

    def set_obstacles(self, boxes: np.ndarray | None) -> None:
        """The obstacle boxes (B, 4) (xmin, ymin, xmax, ymax) a UGV stops at (a UAV flies over)."""
        p = self.p
        b = np.zeros((0, 4)) if boxes is None or p.kind == "uav" else np.asarray(boxes)
        r = p.radius
        self.boxes = [tuple(x) for x in (b.reshape(-1, 4) + (-r, -r, r, r)).tolist()]

    # -- commands ----------------------------------------------------------------------------
    def command_velocity(self, vx: float, vy: float) -> None:
        """A world-frame velocity setpoint (m/s), applied ``latency`` s from now."""
        self.pending.append((self.t + self.p.latency, "vel", (float(vx), float(vy))))

    def command_goto(self, x: float | None, y: float | None = None) -> None:
        """Head for the point (x, y) at full speed (None: cancel), applied after ``latency``."""
        goal = None if x is None else (float(x), float(y))
        self.pending.append((self.t + self.p.latency, "goto", goal))

    def take_cmd_vel(self, vx: float, vy: float) -> None:
        """A ``cmd_vel`` setpoint as a base with a navigation stack takes it: applied unless a
        goal is being followed, and remembered either way, so a goal cancelled by
        :meth:`take_goal` resumes the latest setpoint whichever of the two topics came first."""
        self.latest_cmd_vel = (float(vx), float(vy))
        if not self.navigating:
            self.command_velocity(vx, vy)

    def take_goal(self, goal: tuple[float, float] | None) -> None:
        """Follow a navigation goal (x, y); None cancels one being followed (the latest
        ``cmd_vel`` applies again)."""
        if goal is not None:
            self.navigating = True
            self.command_goto(*goal)
        elif self.navigating:
            self.navigating = False
            self.command_velocity(*self.latest_cmd_vel)

    def take_action(self, action: int, speed: float, goal: tuple[float, float] | None) -> None:
        """An agent's action as ``agent_node`` publishes it and this base takes it: ``goal`` (a
        go-to's target; None for any other action, which cancels a goal) first, then the
        ``cmd_vel`` of a move at ``speed`` m/s (zero for any other action)."""
        self.take_goal(goal)
        d = move_direction(action)
        self.take_cmd_vel(*((0.0, 0.0) if d is None else (d[0] * speed, d[1] * speed)))

    def take_target(self, j: int | None, targets: dict[int, tuple[float, float]]) -> None:
        """An action as the base resolves it in the world it has heard: go to target ``j``
        (None: any other action, which cancels a goal). A target it has not heard of yet is
        awaited, not cancelled: the world snapshot the action's observation was built from can
        reach the base after the action (DDS orders nothing across topics), and cancelling
        stopped the robot for a step; :meth:`update_targets` brings it, another action drops it."""
        self.awaiting = None
        if j is None:
            self.take_goal(None)
        elif j in targets:
            self.take_goal(targets[j])
        else:
            self.awaiting = j
            self.awaited += 1

    def update_targets(self, targets: dict[int, tuple[float, float]]) -> None:
        """A newer world: a go-to awaiting its target follows it now."""
        if self.awaiting is not None and self.awaiting in targets:
            j, self.awaiting = self.awaiting, None
            self.take_goal(targets[j])

    def place(self, x: float, y: float, heading: float = 0.0) -> None:
        """Put the base at (x, y) at rest, every command forgotten (a new episode)."""
        self.x, self.y, self.heading = float(x), float(y), float(heading)
        self.vx = self.vy = self.v = self.w = 0.0
        self.pending.clear()
        self.setpoint, self.goal, self.last_cmd = (0.0, 0.0), None, -math.inf
        self.navigating, self.latest_cmd_vel, self.awaiting = False, (0.0, 0.0), None

    # -- time --------------------------------------------------------------------------------
    def advance(self, dt: float) -> None:
        """Integrate ``dt`` s of robot time (in substeps of at most MAX_SUBSTEP)."""
        end = self.t + max(0.0, float(dt))
        while self.t < end - 1e-12:
            h = min(MAX_SUBSTEP, end - self.t)
            while self.pending and self.pending[0][0] <= self.t + 1e-9:
                _, kind, value = self.pending.popleft()
                if kind == "vel":
                    self.setpoint, self.goal = value, None
                else:
                    self.goal = value
                self.last_cmd = self.t
            self._substep(h)
            self.t += h

    def _target_velocity(self) -> tuple[float, float]:
        if self.t - self.last_cmd > self.p.cmd_timeout:
            return 0.0, 0.0  # no recent command: stop
        s = self.p.max_speed
        if self.goal is None:
            vx, vy = self.setpoint
            n = math.hypot(vx, vy)
            return (vx, vy) if n <= s else (vx * s / n, vy * s / n)
        dx, dy = self.goal[0] - self.x, self.goal[1] - self.y
        d = math.hypot(dx, dy)
        if d < 1e-6:
            return 0.0, 0.0
        speed = min(s, d / 0.25)  # slow down over the last quarter second
        ux, uy = self._steer(dx / d, dy / d)
        return ux * speed, uy * speed

    def _steer(self, ux: float, uy: float) -> tuple[float, float]:
        look = self.p.radius + 0.5 * self.p.max_speed
        for a in _STEER:
            c, s = math.cos(a), math.sin(a)
            cx, cy = ux * c - uy * s, ux * s + uy * c
            if self._free(self.x + cx * look, self.y + cy * look):
                return cx, cy
        return ux, uy

    def _free(self, x: float, y: float) -> bool:
        r = self.p.radius
        if not (r <= x <= self.size[0] - r and r <= y <= self.size[1] - r):
            return False
        return not any(x0 < x < x1 and y0 < y < y1 for x0, y0, x1, y1 in self.boxes)

    def _substep(self, h: float) -> None:
        p = self.p
        self.vx, self.vy, self.v, self.w, self.heading = track(
            p, (self.vx, self.vy, self.v, self.heading), self._target_velocity(), h
        )
        nx, ny = self.x + self.vx * h, self.y + self.vy * h
        if self._free(nx, ny):
            self.x, self.y = nx, ny
        else:  # a wall or an obstacle: stop there (slide along it where one axis is free)
            if self._free(nx, self.y):
                self.x, self.vy = nx, 0.0
            elif self._free(self.x, ny):
                self.y, self.vx = ny, 0.0
            else:
                self.vx = self.vy = 0.0
            self.v = math.hypot(self.vx, self.vy)
        if p.kind == "uav" and math.hypot(self.vx, self.vy) > 1e-9:
            self.heading = math.atan2(self.vy, self.vx)

    # -- odometry ----------------------------------------------------------------------------
    def odometry(self) -> tuple[float, float, float, float, float]:
        """(x, y, heading, vx, vy) as odometry reports them: position and heading noise added."""
        p = self.p
        nx = self.rng.normal(0.0, p.pos_noise, 2) if p.pos_noise > 0 else (0.0, 0.0)
        nh = self.rng.normal(0.0, p.heading_noise) if p.heading_noise > 0 else 0.0
        return (
            self.x + float(nx[0]),
            self.y + float(nx[1]),
            _wrap(self.heading + float(nh)),
            self.vx,
            self.vy,
        )
