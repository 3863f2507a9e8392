"""Combat observation and state vectors, each one gather from a reused float32 scratch.

Observation layout per agent (obs_dim = 4 + 8 * slots + 7 * (A - 1) + 6):
  move feats (4): north/south/east/west available
  enemy slot j (8): visible, attackable, dist/sight, dx/sight, dy/sight, health, ugv, uav
  ally k (7):       visible, dist/sight, dx/sight, dy/sight, health, ugv, uav
  own (6):          health, x/W, y/H, battery, ugv, uav
State: per agent (6) health, x/W, y/H, battery, ugv, uav | per enemy (5) health, x/W, y/H, ugv,
uav | t/episode_limit. Unseen units, the dead and dead observers are zeros.

The scratch is a flat vector of contiguous planes (only the gathered copies are handed out):
  moves (A, 4) | visible, attackable, dist, dx, dy, health: six (A, N) planes, already masked by
  visibility | an (A, N) plane of zeros | unit rows (6, N): health, ugv, uav, x/W, y/H, battery
  (zeros for the dead) | one 0.0
ugv / uav of a seen unit = its visible flag (or the 0.0 cell), so they need no plane.
"""

from __future__ import annotations

import numpy as np

from sim import robots
from sim.scenarios.base import UnitTable


class CombatViews:
    """Builds combat obs (A, obs_dim) and state (state_dim,) from the env's pairwise geometry."""

    def __init__(
        self,
        units: UnitTable,
        n_agents: int,
        n_slots: int,
        others: np.ndarray,
        kind_onehot: np.ndarray,
        inv_size: np.ndarray,
    ) -> None:
        A, N, k = n_agents, units.n, n_slots
        self.n_agents = A
        self.obs_dim = 4 + 8 * k + 7 * (A - 1) + 6
        AN = A * N
        o_mv, o_vis, o_att, o_dist, o_dx, o_dy, o_hp = (
            0,
            4 * A,
            4 * A + AN,
            4 * A + 2 * AN,
            4 * A + 3 * AN,
            4 * A + 4 * AN,
            4 * A + 5 * AN,
        )
        o_zplane = 4 * A + 6 * AN  # (A, N) of zeros, never written
        o_u = o_zplane + AN
        o_zero = o_u + 6 * N
        self.offsets = {
            "moves": o_mv,
            "vis": o_vis,
            "att": o_att,
            "dist": o_dist,
            "dx": o_dx,
            "dy": o_dy,
            "hp": o_hp,
            "units": o_u,
            "size": o_zero + 1,
        }
        """where each plane starts in the scratch (and its size): for the batched views"""
        S = np.zeros(o_zero + 1, dtype=np.float32)
        self._scratch = S
        self._s_moves = S[o_mv:o_vis].reshape(A, 4)
        self._s_vis = S[o_vis:o_att].reshape(A, N)
        self._s_att = S[o_att:o_dist].reshape(A, N)
        self._s_dist = S[o_dist:o_dx].reshape(A, N)
        self._s_dx = S[o_dx:o_dy].reshape(A, N)
        self._s_dy = S[o_dy:o_hp].reshape(A, N)
        self._s_geo = S[o_dist:o_hp].reshape(3, A, N)
        self._s_hp = S[o_hp:o_zplane].reshape(A, N)
        self._s_u = S[o_u:o_zero].reshape(6, N)
        for v in (self._s_moves, self._s_vis, self._s_geo, self._s_u):
            assert np.shares_memory(v, S) and v.flags.c_contiguous
        ugv = units.kind == robots.UGV
        uav = units.kind == robots.UAV
        i_ = np.arange(A)[:, None]

        def unit_block(units: np.ndarray, feats: tuple) -> np.ndarray:
            """(A, M, len(feats)) scratch indices of the pair features of units (A, M)."""
            cell = i_ * N + units
            cols = []
            for f in feats:
                if f == "ugv":
                    cols.append(np.where(ugv[units], o_vis + cell, o_zero))
                elif f == "uav":
                    cols.append(np.where(uav[units], o_vis + cell, o_zero))
                else:
                    cols.append(f + cell)
            return np.stack(cols, axis=-1)

        # per unit u: the plane offsets of its 8 enemy-slot features (+ i * N + u gives the cell);
        # ugv / uav use the visible plane or the all-zero plane
        eb = np.empty((N, 8), dtype=np.intp)
        eb[:, :6] = [o_vis, o_att, o_dist, o_dx, o_dy, o_hp]
        eb[:, 6] = np.where(ugv, o_vis, o_zplane)
        eb[:, 7] = np.where(uav, o_vis, o_zplane)
        self._enemy_base = eb
        enemy_feats = (o_vis, o_att, o_dist, o_dx, o_dy, o_hp, "ugv", "uav")
        ally_feats = (o_vis, o_dist, o_dx, o_dy, o_hp, "ugv", "uav")
        g = np.empty((A, self.obs_dim), dtype=np.intp)
        g[:, :4] = o_mv + i_ * 4 + np.arange(4)
        self._enemy_cols = slice(4, 4 + 8 * k)
        enemies = np.broadcast_to(A + np.arange(k), (A, k))
        g[:, self._enemy_cols] = unit_block(enemies, enemy_feats).reshape(A, -1)
        o = 4 + 8 * k
        g[:, o : o + 7 * (A - 1)] = unit_block(others, ally_feats).reshape(A, -1)
        # unit rows: health, ugv, uav, x/W, y/H, battery; own / state order: health, x, y,
        # battery, ugv, uav
        own = np.array([0, 3, 4, 5, 1, 2])
        g[:, o + 7 * (A - 1) :] = o_u + own * N + i_
        self._obs_gather = g
        self._state_gather = np.concatenate(
            [
                (o_u + own * N + np.arange(A)[:, None]).ravel(),
                (o_u + np.array([0, 3, 4, 1, 2]) * N + np.arange(A, N)[:, None]).ravel(),
            ]
        ).astype(np.intp)
        self.state_dim = len(self._state_gather) + 1
        isa = (1.0 / units.sight[:A]).astype(np.float32).astype(np.float64)
        self._inv_sight_full = np.ascontiguousarray(np.broadcast_to(isa[:, None], (A, N)))
        u0 = np.zeros((6, N))
        u0[1:3] = kind_onehot.T
        u0[5] = 1.0
        self._unit_const = u0  # ugv, uav, battery rows (before alive mask)
        self._inv_health = 1.0 / units.health
        self._inv_size = inv_size
        self.stale = True
        """set by the env whenever hp or positions change: the unit rows are rebuilt on next use"""

    def alive_changed(self, alive: np.ndarray, battery: np.ndarray) -> None:
        """Per-unit rows that only change when someone dies (or at spawn)."""
        self._inv_health_alive = self._inv_health * alive  # dead -> health 0
        self._inv_size_alive = self._inv_size[:, None] * alive  # (2, N), dead -> x, y 0
        np.multiply(self._unit_const[1:3], alive, out=self._s_u[1:3])  # ugv, uav
        bat = self._unit_const[5].copy()
        bat[: self.n_agents] = battery
        np.multiply(bat, alive, out=self._s_u[5])

    def _unit_rows(self, hp: np.ndarray, pos: np.ndarray) -> np.ndarray:
        """(6, N) float32 rows of the scratch: health, ugv, uav, x/W, y/H, battery (dead: 0)."""
        U = self._s_u
        if self.stale:
            np.multiply(hp, self._inv_health_alive, out=U[0])
            np.multiply(pos.T, self._inv_size_alive, out=U[3:5])
            self.stale = False
        return U

    def obs(
        self,
        vis: np.ndarray,
        att: np.ndarray,
        dist: np.ndarray,
        dx: np.ndarray,
        dy: np.ndarray,
        moves: np.ndarray,
        hp: np.ndarray,
        pos: np.ndarray,
        slot: np.ndarray | None = None,
        slot_flat: np.ndarray | None = None,
    ) -> np.ndarray:
        """float32 (A, obs_dim) from the (N, N) pair planes, free moves (A, 4), health and
        positions. ``slot`` (A, k) / ``slot_flat``: the enemy in each slot and its (i, A + slot)
        cell in an (N, N) ravel, when slots are nearest-first (None: slot j is enemy j)."""
        A = self.n_agents
        U = self._unit_rows(hp, pos)
        s_vis = self._s_vis
        s_vis[...] = vis[:A]
        self._s_att[...] = att[:A]
        inv = self._inv_sight_full
        np.multiply(dist[:A], inv, out=self._s_dist)
        np.multiply(dx[:A], inv, out=self._s_dx)
        np.multiply(dy[:A], inv, out=self._s_dy)
        self._s_geo *= s_vis
        np.multiply(s_vis, U[0], out=self._s_hp)
        self._s_moves[...] = moves
        if slot is None:
            g = self._obs_gather
        else:
            g = self._obs_gather.copy()
            g[:, self._enemy_cols] = (slot_flat[:, :, None] + self._enemy_base[slot + A]).reshape(
                A, -1
            )
        return self._scratch.take(g)

    def state(self, hp: np.ndarray, pos: np.ndarray, t_frac: float) -> np.ndarray:
        """float32 (state_dim,) global state; ``t_frac`` = t / episode_limit."""
        st = np.empty(self.state_dim, dtype=np.float32)
        self._unit_rows(hp, pos)
        np.take(self._scratch, self._state_gather, out=st[:-1], mode="clip")
        st[-1] = t_frac
        return st
