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
from sim.scenarios.procedural import ProceduralLongRange, ProceduralMelee
from sim.scenarios.procedural_mission import ProceduralMission

REGISTRY: dict[str, type[ArenaEnv]] = {
    cls.name: cls
    for cls in (
        HomogeneousLongRange,
        HeterogeneousMelee,
        CloseQuartersSwarm,
        CooperativeMission,
        OutnumberedLongRange,
        ProceduralMelee,
        ProceduralLongRange,
        ProceduralMission,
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
    "ProceduralMelee",
    "ProceduralLongRange",
    "ProceduralMission",
]
