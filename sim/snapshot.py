"""``Snapshot``: a read-only copy of an env's world at one moment (``env.snapshot()``).

For code that looks at the world without being part of the dynamics: renderers, the ROS arena
node's odometry and markers, scripted team policies. Built on demand only (a step never pays for
it); every array is a copy (or a view of a per-env constant) with ``writeable = False``, so
holding a snapshot while the env steps on is safe. Body index order: agents first, then opponents.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def frozen(a: np.ndarray, copy: bool = True) -> np.ndarray:
    """A read-only copy of ``a`` (``copy=False``: a read-only view, for arrays that never change)."""
    out = np.array(a, copy=True) if copy else np.asarray(a).view()
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class Snapshot:
    """The world of an env after its last ``reset`` / ``step`` / ``teleport``."""

    t: int
    """steps taken in this episode"""
    episode: int
    """episodes started since ``make_env`` (0 for the first)"""
    n_agents: int
    """bodies ``0..n_agents-1`` are the team, the rest opponents"""
    pos: np.ndarray
    """float64 (n_bodies, 2): positions, m"""
    kind: np.ndarray
    """int64 (n_bodies,): ``sim.robots.UGV`` or ``sim.robots.UAV``"""
    radius: np.ndarray
    """float64 (n_bodies,): body radius, m"""
    health: np.ndarray
    """float64 (n_bodies,): hit points now (0 when dead)"""
    max_health: np.ndarray
    """float64 (n_bodies,): hit points at spawn"""
    alive: np.ndarray
    """bool (n_bodies,)"""
    battery: np.ndarray
    """float64 (n_agents,): fraction of capacity (always 1.0 in combat)"""
    targets: np.ndarray
    """float64 (T, 2): mission targets, m ((0, 2) in combat)"""
    target_known: np.ndarray
    """bool (T,): the team has discovered target j"""
    target_rescued: np.ndarray
    """bool (T,): target j has been rescued"""
    size: tuple[float, float]
    """world (width, height), m"""
    boxes: np.ndarray
    """float64 (B, 4): obstacle boxes (xmin, ymin, xmax, ymax), m"""

    @property
    def n_bodies(self) -> int:
        """agents + opponents"""
        return len(self.pos)
