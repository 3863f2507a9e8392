"""Scripted team policies, one per scenario: proof that each scenario is solvable.

They read the env's ground truth through ``env.snapshot()`` (a scripted controller, not a
learner) and return valid actions (always a subset of ``get_avail_actions()``). A policy that
remembers things between steps keeps its memory itself (per env, per episode), never in the env.

- homogeneous_long_range / outnumbered_long_range / heterogeneous_melee: focus fire (everyone engages the enemy with the
  least health in its reach); units with nothing in reach advance on the team's focus target
  (the weakest enemy); ranged UAVs kite away from melee UGVs closing in.
- close_quarters_swarm: spread into a wide line (no two UGVs within a drone's splash), hold it, and
  strike the nearest drone in reach before it detonates.
- cooperative_mission: UAVs sweep the search region in two lanes then return to the station; UGVs
  top up their batteries, go to the nearest known unclaimed target, and return to recharge when
  the battery would not bring them back.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from sim import robots
from sim.actions import ACTION_NOOP, ACTION_STOP, MOVE_DIRS, N_BASIC_ACTIONS
from sim.snapshot import Snapshot

if TYPE_CHECKING:
    from sim.scenarios.base import ArenaEnv


def _move_towards(
    avail: np.ndarray, pos: np.ndarray, goal: np.ndarray, tol: float = 0.3, step: float = 1.0
) -> int:
    """Available compass move that brings ``pos`` closest to ``goal`` (a move of ``step`` m);
    stop when within ``tol`` or when no move gets closer."""
    d = goal - pos
    n = float(np.hypot(*d))
    if n < tol:
        return ACTION_STOP
    after = np.hypot(*(d[None, :] - MOVE_DIRS * step).T)
    after = np.where(avail[2:6] > 0, after, np.inf)
    k = int(np.argmin(after))
    return 2 + k if after[k] < n - 1e-6 else ACTION_STOP


def _move_away(avail: np.ndarray, pos: np.ndarray, threat: np.ndarray) -> int:
    d = pos - threat
    score = np.where(avail[2:6] > 0, MOVE_DIRS @ d, -np.inf)
    k = int(np.argmax(score))
    return 2 + k if np.isfinite(score[k]) else ACTION_STOP


def _dist_from(pos: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Centre distances (M,) from ``p`` (2,) to ``pos`` (M, 2), as the env computes them."""
    return np.hypot(pos[:, 0] - p[0], pos[:, 1] - p[1])


def focus_fire(env: ArenaEnv) -> np.ndarray:
    """Combat (fixed enemy slots): focus fire on the weakest enemy in reach, advance on the
    team's focus target otherwise; ranged UAVs kite away from melee UGVs closing in."""
    s = env.snapshot()
    A = s.n_agents
    weapon = env.units.weapon
    avail = env.get_avail_actions()
    acts = np.full(A, ACTION_STOP, dtype=np.int64)
    alive_e = s.alive[A:]
    if not alive_e.any():
        return np.where(s.alive[:A], ACTION_STOP, ACTION_NOOP)
    # the team's focus: the weakest live enemy (lowest health fraction), ties -> lowest index
    frac = np.where(alive_e, s.health[A:] / s.max_health[A:], np.inf)
    focus = int(np.argmin(frac))
    melee_e = alive_e & (weapon[A:] == robots.MELEE)
    for i in range(A):
        if not s.alive[i]:
            acts[i] = ACTION_NOOP
            continue
        if weapon[i] == robots.RANGED and s.kind[i] == robots.UAV and melee_e.any():
            edge = _dist_from(s.pos[A:], s.pos[i]) - s.radius[i] - s.radius[A:]
            close = melee_e & (edge < 1.5)
            if close.any():
                j = int(np.argmin(np.where(close, edge, np.inf)))
                acts[i] = _move_away(avail[i], s.pos[i], s.pos[A + j])
                continue
        eng = avail[i, N_BASIC_ACTIONS:] > 0
        if eng.any():
            acts[i] = N_BASIC_ACTIONS + int(np.argmin(np.where(eng, frac, np.inf)))
        else:
            step = env.units.speed[i] * env.dt
            acts[i] = _move_towards(avail[i], s.pos[i], s.pos[A + focus], step=step)
    return acts


def _line_slots(env: ArenaEnv, s: Snapshot, spacing: float) -> np.ndarray:
    """Goal positions (A, 2): a vertical line at the team's start x centred on its start y, in
    the agents' current vertical order (snapshot ``s``) so nobody crosses."""
    A = s.n_agents
    cx, cy = env.config.spawn.team
    height = s.size[1]
    span = min(height - 4.0, spacing * (A - 1))
    slots_y = np.clip(cy + np.linspace(-span / 2.0, span / 2.0, A), 2.0, height - 2.0)
    order = np.argsort(s.pos[:A, 1], kind="stable")
    goal = np.empty((A, 2))
    goal[order, 0] = cx
    goal[order, 1] = slots_y
    return goal


def swarm_spread(env: ArenaEnv) -> np.ndarray:
    """close_quarters_swarm: spread into a line across the drones' path, hold, strike."""
    s = env.snapshot()
    A = s.n_agents
    avail = env.get_avail_actions()
    acts = np.full(A, ACTION_STOP, dtype=np.int64)
    goal = _line_slots(env, s, 3.5)
    for i in range(A):
        if not s.alive[i]:
            acts[i] = ACTION_NOOP
            continue
        eng = avail[i, N_BASIC_ACTIONS:] > 0
        if eng.any():
            acts[i] = N_BASIC_ACTIONS + int(np.argmax(eng))  # slots are nearest-first
        else:
            acts[i] = _move_towards(avail[i], s.pos[i], goal[i], tol=0.6)
    return acts


@dataclass
class _MissionMemory:
    """What the mission policy remembers within one episode."""

    episode: int
    waypoint: dict[int, int] = field(default_factory=dict)
    """UAV i: index of its current sweep waypoint"""
    charging: dict[int, bool] = field(default_factory=dict)
    """robot i: heading home / staying at the station until charged"""


class MissionScoutRescue:
    """cooperative_mission: UAVs sweep then return, UGVs rescue and recharge.

    Remembers each robot's sweep waypoint and charging state, per env and per episode (a new
    episode, ``env.snapshot().episode``, starts afresh)."""

    def __init__(self) -> None:
        self._memory: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def _recall(self, env: ArenaEnv, episode: int, n_agents: int) -> _MissionMemory:
        mem = self._memory.get(env)
        if mem is None or mem.episode != episode:
            mem = _MissionMemory(
                episode, {i: 0 for i in range(n_agents)}, {i: True for i in range(n_agents)}
            )
            self._memory[env] = mem
        return mem

    def __call__(self, env: ArenaEnv) -> np.ndarray:
        """Actions (n_agents,) for the env's current step."""
        s = env.snapshot()
        A = s.n_agents
        m = env.mission
        avail = env.get_avail_actions()
        acts = np.full(A, ACTION_STOP, dtype=np.int64)
        station = env.station
        x0, y0, x1, y1 = env.target_region
        uavs = [i for i in range(A) if s.kind[i] == robots.UAV]
        band = np.linspace(y0, y1, 4 * max(len(uavs), 1) + 1)[1::2]
        lanes = band.reshape(-1, 2)  # two sweep lanes per UAV
        mem = self._recall(env, s.episode, A)
        pending = s.target_known & ~s.target_rescued
        claimed: set[int] = set()
        for i in range(A):
            if not s.alive[i]:
                acts[i] = ACTION_NOOP
                continue
            pos = s.pos[i]
            step_len = env.units.speed[i] * env.dt
            home = float(np.hypot(*(pos - station)))
            need = (home / step_len + 4.0) * env.units.drain[i] + 0.05
            at_station = home <= m.station_radius - 0.3
            if s.battery[i] < need:
                mem.charging[i] = True
            if mem.charging[i]:
                if at_station and s.battery[i] >= 0.97:
                    mem.charging[i] = False
                else:
                    acts[i] = (
                        ACTION_STOP
                        if at_station
                        else _go_home(env, s, i, avail[i], station, step_len)
                    )
                    continue
            if s.kind[i] == robots.UAV:
                # boustrophedon over this UAV's band of the search region, then home
                l1, l2 = lanes[uavs.index(i)]
                wps = [
                    np.array([x0 + 1.0, l1]),
                    np.array([x1 - 1.0, l1]),
                    np.array([x1 - 1.0, l2]),
                    np.array([x0 + 1.0, l2]),
                    station,
                ]
                k = mem.waypoint[i]
                if k < len(wps) - 1 and np.hypot(*(pos - wps[k])) < step_len:
                    mem.waypoint[i] = k = k + 1
                acts[i] = _move_towards(avail[i], pos, wps[k], tol=0.5, step=step_len)
                continue
            cand = [j for j in np.nonzero(pending)[0] if j not in claimed]
            if cand:
                d = s.targets - pos
                tdist = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)  # as the env computes it
                j = min(cand, key=lambda j: tdist[j])
                claimed.add(j)
                acts[i] = N_BASIC_ACTIONS + int(j)
            else:
                acts[i] = _move_towards(
                    avail[i],
                    pos,
                    np.array([(x0 + x1) / 2.0, (y0 + y1) / 2.0]),
                    tol=2.0,
                    step=step_len,
                )
        return acts


def _go_home(
    env: ArenaEnv, s: Snapshot, i: int, avail: np.ndarray, station: np.ndarray, step: float
) -> int:
    """Move of robot ``i`` toward the station (ground robots round the obstacle in front of it)."""
    pos = s.pos[i]
    if s.kind[i] == robots.UGV and not env.arena.segments_clear(pos, station)[()]:
        # go round: aim at the gap in front of the station first
        gap = np.array([station[0] + 11.0, station[1]])
        if pos[0] > gap[0] - 0.5:
            return _move_towards(avail, pos, gap, step=step)
    return _move_towards(avail, pos, station, step=step)


Policy = Callable[["ArenaEnv"], np.ndarray]
"""``policy(env) -> actions (n_agents,)``"""

HEURISTICS: dict[str, Callable[[], Policy]] = {
    "homogeneous_long_range": lambda: focus_fire,
    "outnumbered_long_range": lambda: focus_fire,
    "heterogeneous_melee": lambda: focus_fire,
    "close_quarters_swarm": lambda: swarm_spread,
    "cooperative_mission": MissionScoutRescue,
    "procedural_melee": lambda: focus_fire,
    "procedural_long_range": lambda: focus_fire,
    "procedural_mission": MissionScoutRescue,
}
"""scenario name -> factory of a fresh scripted policy (``sim.heuristic_policy``)"""
