"""A referee for the mission scenarios that scores an episode from the robots' poses alone.

Where the arena has the whole world, a team of real (or stand-in) robots has its poses; the
referee holds what no robot senses directly and a real deployment gets elsewhere: where the
targets are (a person, a detector, a map), when a rescue counts, and (for bases without a battery
monitor) the battery. Per tick (one env step of ``dt`` s of robot time) it applies the mission's
rules with the scenario's own code (``sim.bridge_world.load_world`` and the env's discovery and
reach tests): battery drain (``battery_drain`` moving, half of it hovering for a UAV) and
charging within ``station_radius`` of the station, death on an empty battery, discoveries (UAV
sight, UGV ``ugv_discover_range`` with line of sight) and rescues (a live UGV within
``rescue_radius`` of a known target), the reward and the episode's end. Episodes start where the
arena's do: ``env.reset(seed=sim.episode_seed(seed, e))`` places the team, targets and station.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.bridge_world import MISSION_SCENARIOS, WorldState, load_world, world_of

MOVING_SPEED = 0.05  # m/s: a robot faster than this pays the moving drain


@dataclass(frozen=True)
class TickResult:
    """What one referee tick decided."""

    reward: float
    done: bool
    won: bool
    episode_limit: bool
    discovered: int  # targets found this tick
    rescued: int  # targets rescued this tick


class MissionReferee:
    """Scores ``cooperative_mission`` / ``procedural_mission`` episodes from poses and speeds."""

    def __init__(self, scenario: str, seed: int = 0, **overrides: Any) -> None:
        import sim

        if scenario not in MISSION_SCENARIOS:
            raise ValueError(f"the referee scores {', '.join(MISSION_SCENARIOS)}, not {scenario!r}")
        self.seed = int(seed)
        self.env = sim.make_env(scenario, seed=seed, **overrides)
        m, rw = self.env.mission, self.env.config.reward
        self.n_agents, self.n_targets = self.env.n_agents, m.n_targets
        self.episode_limit = self.env.episode_limit
        self.dt = self.env.dt
        self._scale = rw.max_reward / (
            m.n_targets * (rw.discover_bonus + rw.kill_bonus) + rw.win_bonus
        )
        self.episode = -1
        self.t = 0
        self.total_return = 0.0

    def reset(self, episode: int) -> np.ndarray:
        """Start episode ``episode`` as the arena would; returns the start positions (A, 2)."""
        import sim

        self.env.reset(seed=sim.episode_seed(self.seed, episode))
        self.episode, self.t, self.total_return = int(episode), 0, 0.0
        self.done = False
        self._last_pos = np.array(self.env.pos[: self.n_agents], dtype=np.float64)
        return self._last_pos.copy()

    def world(self) -> WorldState:
        """The ground truth now (every target's position, known or not)."""
        return world_of(self.env)

    def perceived(self) -> WorldState:
        """What the team knows now: undiscovered targets have no position (zeros)."""
        w = self.world()
        t = np.where(w.known[:, None], w.targets, 0.0)
        return WorldState(w.pos, w.battery, w.alive, t, w.known, w.rescued, w.station, w.boxes)

    @property
    def rescued_count(self) -> int:
        """Targets rescued in this episode so far."""
        return int(self.env.rescued.sum())

    @property
    def dead_count(self) -> int:
        """Robots dead (empty battery) in this episode so far."""
        return int((~self.env.alive).sum())

    def tick(self, pos: np.ndarray, speed: np.ndarray) -> TickResult:
        """One step of the mission: the robots moved from the last tick's positions to ``pos``
        (A, 2), at ``speed`` (A,) m/s (above MOVING_SPEED they pay the moving drain)."""
        if self.done:
            raise RuntimeError("the episode is over: reset() first")
        env, m = self.env, self.env.mission
        pos = np.asarray(pos, dtype=np.float64).reshape(self.n_agents, 2)
        alive0 = env.alive
        moving = np.asarray(speed, dtype=np.float64) > MOVING_SPEED
        hover = np.where(env._is_ugv, 0.0, 0.5)
        drain = env.units.drain[: self.n_agents] * np.where(moving, 1.0, hover)
        bat = env.battery - drain * alive0
        # charging where the step began, as in the arena
        at_station = np.hypot(*(self._last_pos - env.station).T) <= m.station_radius
        self._last_pos = pos
        bat = np.where(at_station & alive0, np.minimum(bat + m.charge_rate, 1.0), bat)
        bat = np.maximum(bat, 0.0)
        alive = alive0 & (bat > 0.0)
        w = world_of(env)
        load_world(env, WorldState(pos, bat, alive, w.targets, w.known, w.rescued, w.station, None))
        new_seen = env._discover()  # the env's own sensing rules (line of sight, ranges)
        reach = env._reach & (env.known & ~env.rescued)[None, :]
        new_rescue = reach.any(axis=0)
        env.rescued |= new_rescue
        env._invalidate()
        n_disc, n_resc = int(new_seen.any(axis=0).sum()), int(new_rescue.sum())
        won = bool(env.rescued.all())
        rw = env.config.reward
        reward = (
            rw.discover_bonus * n_disc + rw.kill_bonus * n_resc + (rw.win_bonus if won else 0.0)
        ) * self._scale
        self.t += 1
        self.total_return += reward
        limit = not won and alive.any() and self.t >= self.episode_limit
        self.done = bool(won or not alive.any() or limit)
        return TickResult(float(reward), self.done, won, bool(limit), n_disc, n_resc)
