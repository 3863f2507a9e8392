"""Scripted opponents of the combat scenarios: SMAC's built-in AI idea (SC2 attack-move).

The squad moves toward the centre of the live agents (ground units steer round obstacles); a unit
with an agent in reach stops and fires at the nearest one, and keeps that target while it stays
in reach; when its target dies or leaves reach it spends one step re-acquiring. A squad told to
hold position (``hold``, drawn per episode by the procedural scenarios) never moves. Kamikaze drones
spread their charge (the k-th live drone rushes live agent k mod n) and detonate on contact (the
detonation itself is combat physics: ``CombatEnv._detonate``).

Two implementations of the same rules: ``act`` (numpy, any squad) and ``act_small`` (plain
Python: for a handful of opponents it beats ~30 numpy calls on tiny arrays, profiled).
test_sim_physics checks both give identical results.
"""

from __future__ import annotations

import math

import numpy as np

from sim import robots
from sim.scenarios.base import UnitTable
from sim.scenarios.geometry import Terrain

_ZERO2 = (0.0, 0.0)


class AttackMove:
    """The attack-move AI of the opponents: bodies ``n_agents..`` of ``units``.

    ``target`` (E,) int64 is its memory: the agent each opponent has acquired (-1: none).
    """

    def __init__(self, units: UnitTable, n_agents: int, terrain: Terrain) -> None:
        A = n_agents
        E = units.n - A
        self.n_agents, self.n_opponents = A, E
        self.terrain = terrain
        self.kamikaze = np.nonzero(units.weapon[A:] == robots.KAMIKAZE)[0] + A  # body indices
        self._ugv = units.kind[A:] == robots.UGV
        self._steer = bool(self._ugv.any() and terrain.has_obstacles)
        self.small = E <= 8 and len(self.kamikaze) == 0
        """True when ``act_small`` is the faster implementation"""
        self._speed_col = units.speed[A:, None]
        self._speed_list = units.speed.tolist()
        self._ugv_list = self._ugv.tolist()
        self._ar_e = np.arange(E)
        self.hold = False
        """this episode's stance: True = hold position (fire at agents in reach, never move)"""
        self.reset()

    def reset(self) -> None:
        """Forget every acquired target (episode start)."""
        self.target = np.full(self.n_opponents, -1, dtype=np.int64)

    def act(
        self, alive: np.ndarray, att: np.ndarray, dist: np.ndarray, pos: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of the AI from the env's ``alive`` (N,), attack reach ``att`` (N, N), centre
        distances ``dist`` (N, N) and positions ``pos`` (N, 2).
        Returns (attacker body idx, target body idx, velocities (E, 2))."""
        A = self.n_agents
        alive_a = alive[:A]
        alive_e = alive[A:]
        if np.count_nonzero(alive_a) == 0:
            return self._ar_e[:0], self._ar_e[:0], np.zeros((self.n_opponents, 2))
        att = att[A:, :A]  # (E, A), live pairs only
        has = att.any(axis=1)
        # SC2-style acquisition: keep shooting the acquired target while it stays in reach;
        # once it dies or leaves reach, spend a step re-acquiring the nearest one in reach
        cur = self.target
        keep = (cur >= 0) & att[self._ar_e, cur]
        nearest = np.argmin(np.where(att, dist[A:, :A], np.inf), axis=1)
        new_t = np.where(keep, cur, np.where(has & (cur < 0), nearest, -1))
        self.target = new_t
        fire = (new_t >= 0).nonzero()[0]
        # attack-move as a group toward the centre of the live agents (like an SC2 attack-move
        # order given to the whole squad): the squad keeps its spread
        live = alive_a.nonzero()[0]
        dv = pos[live].sum(axis=0) / len(live) - pos[A:]
        if len(self.kamikaze):
            # the swarm spreads its charge: the k-th live drone rushes live agent k mod n
            kz = self.kamikaze[alive[self.kamikaze]]
            dv[kz - A] = pos[live[np.arange(len(kz)) % len(live)]] - pos[kz]
        movers = alive_e & ~has
        if self.hold:
            movers = movers & False
        dirs = dv * (movers / np.maximum(np.sqrt(np.einsum("ij,ij->i", dv, dv)), 1e-9))[:, None]
        if self._steer:
            ground = (movers & self._ugv).nonzero()[0]
            if len(ground):
                dirs[ground] = self.terrain.steer(ground + A, pos[ground + A], dirs[ground])
        return fire + A, new_t[fire], dirs * self._speed_col

    def act_small(
        self, alive: list, live: list, att: np.ndarray, dist: np.ndarray, pos: list
    ) -> tuple[list, list, list]:
        """``act`` as a plain-Python loop (no kamikaze units): ``alive`` (N,) and ``pos`` (N, 2)
        as lists, ``live`` the live agents' indices. Returns plain lists: attacker body idx,
        target body idx, velocities (E (vx, vy) pairs)."""
        A, E = self.n_agents, self.n_opponents
        if not live:
            return [], [], [[0.0, 0.0]] * E
        att = att[A:, :A].tolist()
        n_live = len(live)
        cx = sum([pos[j][0] for j in live]) / n_live
        cy = sum([pos[j][1] for j in live]) / n_live
        cur = self.target.tolist()
        speed = self._speed_list
        steer = self._steer
        hold = self.hold
        steer_one = self.terrain.steer_one
        ugv = self._ugv_list
        sqrt = math.sqrt
        dist_e = None
        src: list[int] = []
        tgt: list[int] = []
        vel: list = []
        for e in range(E):
            c = cur[e]
            if not alive[A + e]:
                cur[e] = -1
                vel.append(_ZERO2)
                continue
            row = att[e]
            if c >= 0 and row[c]:
                src.append(A + e)
                tgt.append(c)
                vel.append(_ZERO2)
                continue
            if True in row:
                vel.append(_ZERO2)
                if c >= 0:  # target lost: spend this step re-acquiring
                    cur[e] = -1
                    continue
                if dist_e is None:
                    dist_e = dist[A:, :A].tolist()
                de = dist_e[e]
                j = min((j for j in range(A) if row[j]), key=de.__getitem__)
                cur[e] = j
                src.append(A + e)
                tgt.append(j)
                continue
            cur[e] = -1
            if hold:
                vel.append(_ZERO2)
                continue
            px, py = pos[A + e]
            dx, dy = cx - px, cy - py
            k = 1.0 / max(sqrt(dx * dx + dy * dy), 1e-9)  # same rounding as numpy path
            dx, dy = dx * k, dy * k
            if steer and ugv[e]:
                dx, dy = steer_one(A + e, px, py, dx, dy)
            sp = speed[A + e]
            vel.append((dx * sp, dy * sp))
        self.target = np.array(cur, dtype=np.int64)
        return src, tgt, vel
