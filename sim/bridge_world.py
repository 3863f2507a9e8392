"""The mission's observation from a plain world state (what robots can publish), by the arena's
own observation code.

A robot has no arena: what it has is each robot's pose, velocity and battery (odometry, battery
state), the entities the team has perceived (discovered targets, which of them are rescued, the
charging station) and a map of the obstacles. :class:`WorldState` holds exactly that, and
:class:`MissionObserver` turns it into every robot's observation and available-action mask by
loading it into a scenario env and calling the env's own ``get_obs`` / ``get_avail_actions``:
the layout exists once, in ``sim/scenarios/mission.py``, and an observation built here is the
arena's bit for bit (``test_bridge_world.py``).

Only what the mission's observation reads is loaded (positions, alive, battery, targets and
their known / rescued flags, station, obstacles); targets the team has not discovered do not
enter any observation value, so their positions may be anything (the bridge passes zeros).
No ROS, no torch: numpy and the scenario code only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.arena import Arena
from sim.scenarios.geometry import Terrain
from sim.scenarios.mission import CooperativeMission

MISSION_SCENARIOS = ("cooperative_mission", "procedural_mission")


@dataclass(frozen=True, eq=False)
class WorldState:
    """The team's world at one moment, as robots can report it (all in the ``world`` frame, m)."""

    pos: np.ndarray
    """float64 (A, 2): each robot's position"""
    battery: np.ndarray
    """float64 (A,): battery, fraction of capacity (0: empty, the robot is dead)"""
    alive: np.ndarray
    """bool (A,): the robot is working (mission: its battery is not empty)"""
    targets: np.ndarray
    """float64 (T, 2): target positions (only known ones matter)"""
    known: np.ndarray
    """bool (T,): the team has discovered target j"""
    rescued: np.ndarray
    """bool (T,): target j has been rescued"""
    station: np.ndarray
    """float64 (2,): the charging station's centre"""
    boxes: np.ndarray | None = None
    """float64 (B, 4) obstacle boxes (xmin, ymin, xmax, ymax); None: the scenario's map"""
    vel: np.ndarray | None = None
    """float64 (A, 2): velocities (the mission's observation does not use them)"""


def world_of(env: CooperativeMission) -> WorldState:
    """The world state of a mission env now (what a perfect set of robot topics would carry)."""
    snap = env.snapshot()
    A = snap.n_agents
    return WorldState(
        pos=np.array(snap.pos[:A], dtype=np.float64),
        battery=np.array(snap.battery, dtype=np.float64),
        alive=np.array(snap.alive[:A], dtype=bool),
        targets=np.array(snap.targets, dtype=np.float64),
        known=np.array(snap.target_known, dtype=bool),
        rescued=np.array(snap.target_rescued, dtype=bool),
        station=env.station,
        boxes=np.array(snap.boxes, dtype=np.float64),
    )


def set_obstacles(env: CooperativeMission, boxes: np.ndarray) -> None:
    """Give ``env`` the obstacle map ``boxes`` (B, 4) (xmin, ymin, xmax, ymax): its walls and
    occupancy grids are rebuilt as ``procedural_mission`` rebuilds them each episode."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    if np.array_equal(b, env.arena.boxes):
        return
    cfg, u = env.config, env.units
    env.arena = Arena(
        cfg.world.width,
        cfg.world.height,
        [(x0, y0, x1 - x0, y1 - y0) for x0, y0, x1, y1 in b.tolist()],
        u.kind,
        u.radius,
        cfg.physics_substeps,
    )
    is_ugv = env._is_ugv
    env._terrain = Terrain(env.arena, is_ugv, u.radius, env._step_len, env.n_agents)
    env._ground_los = bool(is_ugv.any() and len(env.arena.boxes))


def load_world(env: CooperativeMission, w: WorldState) -> None:
    """Put the world state ``w`` into ``env`` (no physics step: the pymunk bodies are not
    moved) and recompute its sensing, so ``env.get_obs()`` / ``get_avail_actions()`` /
    ``get_state()`` describe ``w``. Raises ValueError for arrays of the wrong shape."""
    A, T = env.n_agents, env.mission.n_targets
    shapes = {
        "pos": (np.shape(w.pos), (A, 2)),
        "battery": (np.shape(w.battery), (A,)),
        "alive": (np.shape(w.alive), (A,)),
        "targets": (np.shape(w.targets), (T, 2)),
        "known": (np.shape(w.known), (T,)),
        "rescued": (np.shape(w.rescued), (T,)),
        "station": (np.shape(w.station), (2,)),
    }
    for name, (got, want) in shapes.items():
        if got != want:
            raise ValueError(f"world state: {name} has shape {got}, expected {want}")
    if w.boxes is not None:
        set_obstacles(env, w.boxes)
    env.pos = np.array(w.pos, dtype=np.float64)
    env.battery = np.array(w.battery, dtype=np.float64)
    alive = np.array(w.alive, dtype=bool)
    env._alive = alive
    env._ugv_alive = (env._is_ugv & alive)[:, None]
    env.targets = np.array(w.targets, dtype=np.float64)
    env.known = np.array(w.known, dtype=bool)
    env.rescued = np.array(w.rescued, dtype=bool)
    env._station = np.array(w.station, dtype=np.float64)
    env._refresh()
    env._invalidate()


class MissionObserver:
    """Every robot's observation and mask from a :class:`WorldState`, by the scenario's code."""

    def __init__(self, scenario: str, seed: int = 0, **overrides: Any) -> None:
        import sim

        if scenario not in MISSION_SCENARIOS:
            raise ValueError(
                f"the observation bridge supports {', '.join(MISSION_SCENARIOS)}, not {scenario!r}"
            )
        self.env: CooperativeMission = sim.make_env(scenario, seed=seed, **overrides)
        self.info = self.env.get_env_info()
        self.static_boxes = np.array(
            config_boxes(self.env.config.world.obstacles), dtype=np.float64
        ).reshape(-1, 4)
        """the scenario config's obstacle map (B, 4)"""

    @property
    def n_agents(self) -> int:
        """Team size."""
        return self.env.n_agents

    @property
    def n_targets(self) -> int:
        """Target slots of the scenario (entity ids 0..n_targets-1)."""
        return self.env.mission.n_targets

    def observe(self, w: WorldState) -> tuple[np.ndarray, np.ndarray]:
        """(obs float32 (A, obs_dim), avail int8 (A, n_actions)) of world ``w``."""
        load_world(self.env, w)
        return self.env.get_obs().copy(), self.env.get_avail_actions().copy()


def config_boxes(obstacles: Sequence[Sequence[float]]) -> list[tuple[float, float, float, float]]:
    """Scenario-config obstacles (x, y, w, h) as boxes (xmin, ymin, xmax, ymax)."""
    return [(x, y, x + w, y + h) for x, y, w, h in obstacles]
