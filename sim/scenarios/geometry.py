"""Geometry the scenarios share: where each robot may stand, compass-move masks, steering round
obstacles, and sight lines between ground robots.

Point queries in a step's hot path go through precomputed occupancy grids (``Arena.occupancy_grid``,
one per class of robot: ground or aerial, and body radius), so any number of probes costs one
fancy-index lookup.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from sim.actions import MOVE_DIRS
from sim.arena import Arena

# steering candidates, in order of preference: straight on, then +-45, then +-90 degrees
STEER_ANGLES = np.deg2rad([0.0, 45.0, -45.0, 90.0, -90.0])
STEER_COS = np.cos(STEER_ANGLES)
STEER_SIN = np.sin(STEER_ANGLES)
STEER_CS = list(zip(STEER_COS.tolist(), STEER_SIN.tolist()))


def steer_candidates(dirs: np.ndarray) -> np.ndarray:
    """(M, 5, 2): the directions ``dirs`` (M, 2) turned by each steering angle."""
    dx, dy = dirs[:, 0:1], dirs[:, 1:2]
    return np.stack([dx * STEER_COS - dy * STEER_SIN, dx * STEER_SIN + dy * STEER_COS], axis=-1)


class Terrain:
    """Free space per robot: one occupancy grid per (ground?, radius) class of robot.

    Ground robots avoid the walls and the obstacles inflated by their radius; aerial ones the
    walls only. ``look`` (n,) is how far ahead a robot probes before moving: one step
    (``step_len``) plus its radius. Robots ``0..n_agents-1`` take compass moves.
    """

    def __init__(
        self,
        arena: Arena,
        ground: np.ndarray,
        radius: np.ndarray,
        step_len: np.ndarray,
        n_agents: int,
    ) -> None:
        self.arena = arena
        self.has_obstacles = len(arena.boxes) > 0
        keys = sorted({(bool(g), float(r)) for g, r in zip(ground, radius)})
        self.grids = np.stack(
            [arena.occupancy_grid(r, obstacles=g) for g, r in keys]
        )  # (G, nx, ny)
        self.gid = np.array([keys.index((bool(g), float(r))) for g, r in zip(ground, radius)])
        self.look = step_len + radius
        self._n_agents = n_agents
        self._gid_a = self.gid[:n_agents, None]
        self._move_off = MOVE_DIRS[None] * step_len[:n_agents, None, None]  # (A, 4, 2)

    def free(self, idx: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """(M, C) bool: candidate points ``pts`` (M, C, 2) of robots ``idx`` (M,) are free for them."""
        ix, iy = self.arena.cells(pts)
        return self.grids[self.gid[idx][:, None], ix, iy]

    def free_moves(self, pos: np.ndarray) -> np.ndarray:
        """(..., A, 4) bool: one step north / south / east / west is free for each agent, from the
        positions ``pos`` (..., n, 2) of every robot (leading axes: a batch of envs)."""
        ix, iy = self.arena.cells(pos[..., : self._n_agents, None, :] + self._move_off)
        return self.grids[self._gid_a, ix, iy]

    def steer(self, idx: np.ndarray, pos: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Turn unit directions ``dirs`` (M, 2) of robots ``idx`` at ``pos`` (M, 2) by the first
        of 0, +-45, +-90 degrees whose probe point is free (straight on if none is)."""
        if not self.has_obstacles or len(idx) == 0:
            return dirs
        look = self.look[idx]
        ix, iy = self.arena.cells(pos + dirs * look[:, None])
        blocked = ~self.grids[self.gid[idx], ix, iy]
        if not blocked.any():
            return dirs
        b = np.flatnonzero(blocked)
        cand = steer_candidates(dirs[b])
        free = self.free(idx[b], pos[b][:, None, :] + cand * look[b][:, None, None])
        out = dirs.copy()
        out[b] = cand[np.arange(len(b)), np.argmax(free, axis=1)]  # all blocked -> straight on
        return out

    def steer_one(self, i: int, px: float, py: float, dx: float, dy: float) -> tuple[float, float]:
        """``steer`` for one robot ``i`` at (px, py), in plain Python (cheaper than numpy for a
        handful of robots): the first free of 0, +-45, +-90 degrees, else straight on."""
        look = self._look_list[i]
        grid = self._grid_lists[self._gid_list[i]]
        inv, pad = self._cell_inv, self.arena.PAD
        for c, s in STEER_CS:
            ux, uy = dx * c - dy * s, dx * s + dy * c
            if grid[int((px + ux * look + pad) * inv)][int((py + uy * look + pad) * inv)]:
                return ux, uy
        return dx, dy

    # plain-Python copies for steer_one, built on first use (the grids as nested lists are large)
    @cached_property
    def _grid_lists(self) -> list:
        return [g.tolist() for g in self.grids]

    @cached_property
    def _look_list(self) -> list[float]:
        return self.look.tolist()

    @cached_property
    def _gid_list(self) -> list[int]:
        return self.gid.tolist()

    @cached_property
    def _cell_inv(self) -> float:
        return 1.0 / self.arena.CELL


class GroundSightlines:
    """Obstacles block the line between two ground robots (a UAV flies above them): a slab test
    of every ground pair with at least one agent (index < ``n_agents``) against every box."""

    def __init__(self, arena: Arena, ground: np.ndarray, n_agents: int) -> None:
        g = np.flatnonzero(ground)
        self._ground = g.tolist()
        iu, ju = np.triu_indices(len(g), k=1)
        keep = g[iu] < n_agents  # opponent-opponent sight is never used
        li, lj = g[iu][keep], g[ju][keep]
        self._i, self._j = li, lj
        self._ij = (np.concatenate((li, lj)), np.concatenate((lj, li)))
        b = arena.boxes
        self._box_list = [tuple(r) for r in b.tolist()]
        self._box_lo = b[None, :, 0:2]  # (1, B, 2)
        self._box_hi = b[None, :, 2:4]
        self.needed = len(g) > 1 and len(b) > 0 and len(li) > 0

    def mask(self, vis: np.ndarray, p: np.ndarray, pl: list) -> None:
        """Clear ``vis`` (N, N) in place where a box blocks the line between two ground robots at
        positions ``p`` (N, 2) (``pl``: the same as lists)."""
        # broad phase: no box meets the ground robots' bounding box -> no line can be blocked
        xs = [pl[i][0] for i in self._ground]
        ys = [pl[i][1] for i in self._ground]
        lox, hix, loy, hiy = min(xs), max(xs), min(ys), max(ys)
        for x0, y0, x1, y1 in self._box_list:
            if x0 <= hix and x1 >= lox and y0 <= hiy and y1 >= loy:
                break
        else:
            return
        pi = p[self._i][:, None, :]
        inv = 1.0 / (p[self._j][:, None, :] - pi + 1e-12)  # (P, 1, 2) pairs i < j
        t1 = (self._box_lo - pi) * inv  # (P, B, 2) slab crossings
        t2 = (self._box_hi - pi) * inv
        near = np.minimum(t1, t2)
        far = np.maximum(t1, t2)
        t_in = np.maximum(np.maximum(near[..., 0], near[..., 1]), 0.0)  # entry into box (P, B)
        t_out = np.minimum(np.minimum(far[..., 0], far[..., 1]), 1.0)  # exit
        clear = (t_out < t_in).all(axis=1)
        vis[self._ij] &= np.concatenate((clear, clear))
