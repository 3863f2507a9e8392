"""The procedural cooperative mission: the cooperative_mission rules (``mission.py``) on a world
drawn per episode from its seed, so no memorised route finds the targets.

Per episode, from the env's seeded rng, in this order:
  1. the orientation: a random multiple of 90 degrees (0 or 180 in a non-square world);
  2. the charging station, uniform in ``procedural.station_region``; the team starts on it;
  3. the obstacles (``procedural.obstacles``): a count, then each box's size and place inside
     ``region``, at least ``gap`` from every other box and clear of the station's surroundings;
  4. the targets, uniform in the mission's ``target_region`` (clear of the obstacles);
the station, the boxes and the target region are turned by the orientation about the world
centre before the targets are drawn in the turned region. The world (walls, boxes: a pymunk space and its occupancy grids) is rebuilt each episode.
The state ends with the station's position (x / W, y / H): the critic sees where home is.
"""

from __future__ import annotations

import math

import numpy as np

from sim.arena import Arena
from sim.config import ConfigError
from sim.scenarios.geometry import Terrain
from sim.scenarios.mission import CooperativeMission
from sim.scenarios.schema import ObstacleDraw

_STATION_CLEAR = 3.0  # free margin round the station disc (the team's start formation), m


def _turn(p: np.ndarray, k: int, centre: np.ndarray) -> np.ndarray:
    """Points (..., 2) turned by k * 90 degrees about ``centre``."""
    q = p - centre
    for _ in range(k % 4):
        q = np.stack([-q[..., 1], q[..., 0]], axis=-1)
    return q + centre


def turn_box(box: tuple, k: int, centre: np.ndarray) -> tuple[float, float, float, float]:
    """A box (xmin, ymin, xmax, ymax) turned by k * 90 degrees about ``centre`` (still a box)."""
    c = _turn(np.array([[box[0], box[1]], [box[2], box[3]]], dtype=np.float64), k, centre)
    lo, hi = c.min(axis=0), c.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def draw_boxes(
    rng: np.random.Generator, od: ObstacleDraw, clear_of: tuple[np.ndarray, float]
) -> list[tuple[float, float, float, float]]:
    """Boxes (xmin, ymin, xmax, ymax) of one episode: ``od.count`` of them inside ``od.region``,
    ``od.gap`` apart, none within ``clear_of`` = (centre, radius); a box that finds no place in
    200 draws is left out."""
    x0, y0, x1, y1 = od.region
    n = int(rng.integers(od.count[0], od.count[1] + 1))
    c, rad = clear_of
    g = od.gap
    boxes: list[tuple[float, float, float, float]] = []
    for _ in range(n):
        for _ in range(200):
            w = rng.uniform(od.width[0], od.width[1])
            h = rng.uniform(od.height[0], od.height[1])
            bx = rng.uniform(x0, max(x0, x1 - w))
            by = rng.uniform(y0, max(y0, y1 - h))
            b = (bx, by, bx + w, by + h)
            apart = all(
                b[2] + g <= o[0] or o[2] + g <= b[0] or b[3] + g <= o[1] or o[3] + g <= b[1]
                for o in boxes
            )
            near = np.clip(c, (b[0], b[1]), (b[2], b[3]))  # the box's point nearest the centre
            if apart and math.hypot(*(c - near)) > rad:
                boxes.append(b)
                break
    return boxes


class ProceduralMission(CooperativeMission):
    """cooperative_mission with station, obstacles, targets and orientation drawn per episode."""

    name = "procedural_mission"
    procedural_keys = frozenset(("rotate", "station_region", "obstacles"))

    def _precompute(self) -> None:
        super()._precompute()
        pr = self.config.procedural
        if pr is None or pr.station_region is None:
            raise ConfigError(f"{self.name} needs procedural.station_region")
        self.procedural = pr
        w, h = self.arena.width, self.arena.height
        self._centre = np.array([w / 2.0, h / 2.0])
        self._turns = (4 if w == h else 2) if pr.rotate else 1
        self._kinds, self._radii = self.units.kind, self.units.radius

    def _spawn(self) -> None:
        pr, m, rng = self.procedural, self.mission, self.rng
        k = int(rng.integers(self._turns)) * (4 // self._turns if self._turns > 1 else 0)
        sx0, sy0, sx1, sy1 = pr.station_region
        station = rng.uniform((sx0, sy0), (sx1, sy1))
        boxes = []
        if pr.obstacles is not None:
            boxes = draw_boxes(rng, pr.obstacles, (station, m.station_radius + _STATION_CLEAR))
        c = self._centre
        boxes = [turn_box(b, k, c) for b in boxes]
        cfg = self.config
        self.arena = Arena(
            cfg.world.width,
            cfg.world.height,
            [(b[0], b[1], b[2] - b[0], b[3] - b[1]) for b in boxes],
            self._kinds,
            self._radii,
            cfg.physics_substeps,
        )
        A = self.n_agents
        self._terrain = Terrain(self.arena, self._is_ugv, self.units.radius, self._step_len, A)
        self._ground_los = bool(self._is_ugv.any() and len(self.arena.boxes))
        self._station = _turn(station, k, c)
        self._team_centre = tuple(self._station.tolist())
        self.target_region = turn_box(m.target_region, k, c)
        self.orientation = 90 * k
        """this episode's orientation, degrees"""
        super()._spawn()

    def _compute_state(self) -> np.ndarray:
        st = super()._compute_state()
        home = (self._station * self._inv_size).astype(np.float32)
        return np.concatenate([st[:-1], home, st[-1:]])
