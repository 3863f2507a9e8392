"""Robot kinds (UGV / UAV), unit types and the collision layers they live on.

A *kind* is the physical platform: it fixes the collision layer (ground robots hit obstacles,
aerial robots fly over them) and whether obstacles block its line of sight. A *unit type* is a
kind plus mission stats (health, speed, sensing, weapon), declared per scenario in
``config/scenarios/<name>.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import pymunk

from sim.config import ConfigError

KIND_NAMES = ("ugv", "uav")
UGV, UAV = 0, 1

WEAPONS = ("ranged", "melee", "kamikaze", "none")
RANGED, MELEE, KAMIKAZE, NO_WEAPON = 0, 1, 2, 3

# Collision categories (bit masks) for pymunk.ShapeFilter.
CAT_WALL = 0b0001
CAT_OBSTACLE = 0b0010
CAT_UGV = 0b0100
CAT_UAV = 0b1000

# A pair collides iff (a.categories & b.mask) and (b.categories & a.mask).
# UGVs: walls, obstacles and other UGVs. UAVs: walls and other UAVs (they fly over obstacles and
# over ground robots).
UGV_FILTER = pymunk.ShapeFilter(categories=CAT_UGV, mask=CAT_WALL | CAT_OBSTACLE | CAT_UGV)
UAV_FILTER = pymunk.ShapeFilter(categories=CAT_UAV, mask=CAT_WALL | CAT_UAV)
STATIC_WALL_FILTER = pymunk.ShapeFilter(categories=CAT_WALL)
STATIC_OBSTACLE_FILTER = pymunk.ShapeFilter(categories=CAT_OBSTACLE)
DEAD_FILTER = pymunk.ShapeFilter(categories=0, mask=0)  # a disabled robot collides with nothing
KIND_FILTERS = (UGV_FILTER, UAV_FILTER)


@dataclass(frozen=True)
class UnitType:
    """One unit type of a scenario (all lengths in metres, times in seconds)."""

    kind: Literal["ugv", "uav"]
    """platform: 'ugv' (ground, blocked by obstacles) or 'uav' (aerial, flies over them)"""
    health: float
    """hit points"""
    speed: float
    """top speed, m/s"""
    sight: float
    """sensing radius, m (centre to centre)"""
    weapon: Literal["ranged", "melee", "kamikaze", "none"] = "none"
    """'ranged' / 'melee': attacks one target per step; 'kamikaze': detonates on contact"""
    weapon_range: float = 0.0
    """attack reach, m, edge to edge (kamikaze: trigger distance)"""
    damage: float = 0.0
    """damage per step of attacking (kamikaze: splash damage per victim)"""
    splash_radius: float = 0.0
    """kamikaze only: radius around the detonation point, m (centre to victim centre)"""
    radius: float = 0.5
    """body radius, m"""
    battery_drain: float = 0.0
    """battery fraction used per step while moving (mission); half of it while hovering/idle for UAVs"""

    def __post_init__(self) -> None:
        for name in ("health", "speed", "sight", "radius"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"unit type: {name} must be > 0, got {getattr(self, name)}")
        if (
            self.weapon_range < 0
            or self.damage < 0
            or self.splash_radius < 0
            or self.battery_drain < 0
        ):
            raise ConfigError(
                "unit type: weapon_range, damage, splash_radius, battery_drain must be >= 0"
            )
        if self.weapon == "kamikaze" and self.splash_radius <= 0:
            raise ConfigError("unit type: a kamikaze unit needs splash_radius > 0")

    @property
    def kind_id(self) -> int:
        return KIND_NAMES.index(self.kind)

    @property
    def weapon_id(self) -> int:
        return WEAPONS.index(self.weapon)
