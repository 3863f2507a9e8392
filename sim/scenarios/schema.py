"""Typed scenario configuration, loaded strictly from ``config/scenarios/<name>.yaml``."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from sim.config import ConfigError, from_dict, load_yaml
from sim.paths import CONFIG_DIR
from sim.robots import UnitType


@dataclass
class Squad:
    type: str
    """a key of ``unit_types``"""
    count: int
    """how many units of this type"""


@dataclass
class WorldConfig:
    width: float = 32.0
    """world width, m"""
    height: float = 32.0
    """world height, m"""
    obstacles: list[tuple[float, float, float, float]] = field(default_factory=list)
    """boxes (x, y, w, h): lower-left corner and size, m"""


@dataclass
class SpawnConfig:
    team: tuple[float, float] = (8.0, 16.0)
    """centre of the learning team's start formation, m"""
    opponents: tuple[float, float] = (24.0, 16.0)
    """centre of the opponents' start formation, m"""
    spacing: float = 1.5
    """distance between neighbours in a formation column, m"""
    jitter: float = 0.5
    """uniform random offset added to every start position (per axis, +-), m"""
    team_columns: int = 1
    """formation columns of the learning team (rows fill first)"""
    opponent_columns: int = 1
    """formation columns of the opponents"""
    opponent_spacing: float = 1.5
    """distance between opponent neighbours, m"""


@dataclass
class RewardConfig:
    kill_bonus: float = 10.0
    """raw reward per enemy killed (mission: per target rescued)"""
    win_bonus: float = 200.0
    """raw reward for winning (mission: all targets rescued)"""
    max_reward: float = 20.0
    """the raw episode maximum is scaled to this"""
    discover_bonus: float = 0.0
    """mission only: raw reward per target discovered"""


@dataclass
class MissionConfig:
    n_targets: int = 4
    """targets to find and rescue"""
    target_region: tuple[float, float, float, float] = (14.0, 2.0, 30.0, 30.0)
    """targets appear uniformly in this box (xmin, ymin, xmax, ymax), away from obstacles"""
    station: tuple[float, float] = (3.0, 16.0)
    """charging station centre, m"""
    station_radius: float = 2.5
    """robots within this distance of the station recharge"""
    charge_rate: float = 0.15
    """battery fraction regained per step at the station"""
    rescue_radius: float = 1.0
    """a UGV whose edge is this close to a target rescues it"""
    ugv_discover_range: float = 3.0
    """a UGV discovers targets this close (with line of sight); UAVs use their sight"""
    start_battery: tuple[float, float] = (0.6, 1.0)
    """initial battery drawn uniformly from this range"""


@dataclass
class ScenarioConfig:
    episode_limit: int
    """steps per episode before time-out"""
    world: WorldConfig
    unit_types: dict[str, UnitType]
    team: list[Squad]
    """the learning team, in agent order"""
    opponents: list[Squad] = field(default_factory=list)
    step_seconds: float = 0.5
    """simulated seconds per env step"""
    physics_substeps: int = 2
    """pymunk steps per env step"""
    spawn: SpawnConfig = field(default_factory=SpawnConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    enemy_slots: int = 0
    """0: observation slot / engage action j is enemy j; k > 0: the k nearest visible enemies"""
    mission: MissionConfig | None = None

    def __post_init__(self) -> None:
        if self.episode_limit <= 0 or self.physics_substeps <= 0 or self.step_seconds <= 0:
            raise ConfigError("episode_limit, physics_substeps, step_seconds must be > 0")
        for sq in list(self.team) + list(self.opponents):
            if sq.type not in self.unit_types:
                raise ConfigError(
                    f"squad type {sq.type!r} is not in unit_types {sorted(self.unit_types)}"
                )
            if sq.count <= 0:
                raise ConfigError(f"squad {sq.type!r}: count must be > 0")
        if self.enemy_slots < 0:
            raise ConfigError("enemy_slots must be >= 0")


def _merge(base: dict[str, Any], over: Mapping[str, Any], where: str) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v, f"{where}.{k}")
        else:
            out[k] = copy.deepcopy(v)
    return out


def load_scenario_config(name: str, overrides: Mapping[str, Any] | None = None) -> ScenarioConfig:
    """Read ``config/scenarios/<name>.yaml``, deep-merge ``overrides`` (nested dicts merge,
    other values replace) and build the typed config; unknown keys raise ConfigError."""
    path = CONFIG_DIR / "scenarios" / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"no scenario config {path}")
    data = _merge(load_yaml(path), overrides or {}, name)
    return from_dict(ScenarioConfig, data, name)
