"""Scenario registry: one class per scenario, configured by config/scenarios/<name>.yaml."""

from __future__ import annotations

from sim.scenarios.base import ArenaEnv
from sim.scenarios.combat import (
    CloseQuartersSwarm,
    CombatEnv,
    HeterogeneousMelee,
    HomogeneousLongRange,
    OutnumberedLongRange,
)
from sim.scenarios.mission import CooperativeMission

REGISTRY: dict[str, type[ArenaEnv]] = {
    cls.name: cls
    for cls in (
        HomogeneousLongRange,
        HeterogeneousMelee,
        CloseQuartersSwarm,
        CooperativeMission,
        OutnumberedLongRange,
    )
}

__all__ = [
    "REGISTRY",
    "ArenaEnv",
    "CombatEnv",
    "HomogeneousLongRange",
    "HeterogeneousMelee",
    "CloseQuartersSwarm",
    "CooperativeMission",
    "OutnumberedLongRange",
]
