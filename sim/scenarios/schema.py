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
class ReflectLayout:
    x: tuple[float, float] = (3.0, 10.0)
    """local distance range from the centre line: the team on one side, the opponents mirrored"""
    y: float = 8.0
    """local half-width along the centre line, m"""


@dataclass
class SurroundedLayout:
    centre_radius: float = 2.5
    """the team starts within this distance of the world centre, m"""
    ring: tuple[float, float] = (9.0, 11.0)
    """distance range of each opponent group's centre from the world centre, m"""
    groups: tuple[int, int] = (1, 3)
    """how many opponent groups (uniform, at most one per opponent)"""
    group_radius: float = 2.0
    """a group's units start within this distance of its centre, m"""


@dataclass
class OpponentDraw:
    count: tuple[int, int] = (1, 1)
    """opponents per episode, uniform in [lo, hi]"""
    types: dict[str, float] = field(default_factory=dict)
    """unit type -> probability of each opponent being of it (the scenario's ``opponents`` squads
    are the pool: at most that many of each type; a draw over a cap is redrawn)"""
    hold: float = 0.0
    """probability that the squad holds position this episode (fires at agents in reach, never
    moves: the team has to find it) instead of attack-moving toward the team"""


@dataclass
class ObstacleDraw:
    count: tuple[int, int] = (0, 0)
    """boxes per episode, uniform in [lo, hi]"""
    width: tuple[float, float] = (1.0, 3.0)
    """box width range, m"""
    height: tuple[float, float] = (2.0, 6.0)
    """box height range, m"""
    region: tuple[float, float, float, float] = (8.0, 2.0, 30.0, 30.0)
    """boxes lie inside this region (xmin, ymin, xmax, ymax)"""
    gap: float = 1.5
    """minimum free distance between two boxes, m (ground robots pass between them)"""


@dataclass
class ProceduralConfig:
    """What each episode draws from its seed (combat: layout, opponents, absent team slots;
    mission: station, obstacles, orientation)."""

    layouts: dict[str, float] = field(default_factory=lambda: {"reflect": 0.5, "surrounded": 0.5})
    """combat: start layout -> probability ('reflect', 'surrounded')"""
    rotate: bool = True
    """combat: turn the layout by a uniform random angle about the world centre (mission: by a
    random multiple of 90 degrees)"""
    reflect: ReflectLayout = field(default_factory=ReflectLayout)
    surrounded: SurroundedLayout = field(default_factory=SurroundedLayout)
    opponents: OpponentDraw | None = None
    """combat: the opponents' count and composition (None: the whole squad list, every episode)"""
    team_absent: tuple[int, int] = (0, 0)
    """how many team slots are absent at the start (uniform in [lo, hi]; dead from step 0)"""
    clearance: float = 0.2
    """minimum free distance between two start positions, m"""
    station_region: tuple[float, float, float, float] | None = None
    """mission: the station's centre is drawn uniformly in this box (the team starts on it)"""
    obstacles: ObstacleDraw | None = None
    """mission: obstacles drawn per episode (None: the world's fixed obstacles)"""

    def __post_init__(self) -> None:
        bad = sorted(set(self.layouts) - {"reflect", "surrounded"})
        if bad or not self.layouts or any(p < 0 for p in self.layouts.values()):
            raise ConfigError(
                f"procedural.layouts: {dict(self.layouts)} must map 'reflect' / 'surrounded' "
                "to probabilities >= 0"
            )
        if sum(self.layouts.values()) <= 0:
            raise ConfigError("procedural.layouts: the probabilities sum to 0")
        ranges = {
            "reflect.x": self.reflect.x,
            "surrounded.ring": self.surrounded.ring,
            "surrounded.groups": self.surrounded.groups,
        }
        if self.obstacles is not None:
            o = self.obstacles
            ranges.update({"obstacles.count": o.count, "obstacles.width": o.width})
            ranges["obstacles.height"] = o.height
        for key, (lo, hi) in ranges.items():
            if not 0 <= lo <= hi:
                raise ConfigError(f"procedural.{key}: need 0 <= lo <= hi, got {[lo, hi]}")
        if self.surrounded.groups[0] < 1 or self.clearance < 0:
            raise ConfigError("procedural: surrounded.groups needs >= 1 group, clearance >= 0")
        lo, hi = self.team_absent
        if not 0 <= lo <= hi:
            raise ConfigError(f"procedural.team_absent: need 0 <= lo <= hi, got {[lo, hi]}")
        if self.opponents is not None:
            lo, hi = self.opponents.count
            if not 1 <= lo <= hi:
                raise ConfigError(f"procedural.opponents.count: need 1 <= lo <= hi, got {[lo, hi]}")
            w = self.opponents.types
            if not w or any(p < 0 for p in w.values()) or sum(w.values()) <= 0:
                raise ConfigError("procedural.opponents.types: need probabilities >= 0, sum > 0")


@dataclass
class RobustnessConfig:
    """Domain randomisation (``sim.robustness``): what robots' perception and actuation vary."""

    obs_pos_noise: float = 0.0
    """m: std of the noise on every robot's position in every observation, per axis and step"""
    action_repeat: float = 0.0
    """probability that a robot's previous action is applied instead of its new one"""
    base_motion: bool = False
    """robots move by the stand-in bases' motion models, not at their commanded velocity"""
    motion_jitter: float = 0.0
    """per episode and robot, the bases' limits scaled by U[1 - j, 1 + j] (needs a motion model)"""
    standin_bases: bool = False
    """robots are standin_base's bases (its motion, goal following and stops), not pymunk's"""

    def __post_init__(self) -> None:
        if not (self.obs_pos_noise >= 0 and 0 <= self.action_repeat <= 1):
            raise ConfigError(
                f"robustness: obs_pos_noise must be >= 0 m and action_repeat in [0, 1], got "
                f"{self.obs_pos_noise} and {self.action_repeat}"
            )
        if not 0 <= self.motion_jitter < 1:
            raise ConfigError(
                f"robustness: motion_jitter must be in [0, 1), got {self.motion_jitter}"
            )
        if self.base_motion and self.standin_bases:
            raise ConfigError("robustness: base_motion and standin_bases: choose one")
        if self.motion_jitter and not (self.base_motion or self.standin_bases):
            raise ConfigError(
                "robustness: motion_jitter needs base_motion: true or standin_bases: true"
            )

    def varies(self) -> bool:
        """Whether these options change anything (all off: nothing is drawn)."""
        return bool(
            self.obs_pos_noise or self.action_repeat or self.base_motion or self.standin_bases
        )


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
    procedural: ProceduralConfig | None = None
    """per-episode draws (sim.scenarios.procedural); None: the fixed layout of ``spawn``"""
    open_loop: bool = False
    """every observation is only [one-hot agent id, t / episode_limit] (the open-loop check)"""
    robustness: RobustnessConfig | None = None
    """domain randomisation of perception and actuation (mission scenarios; sim.robustness)"""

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
        if self.robustness is not None and self.mission is None:
            raise ConfigError(
                "robustness: only the mission scenarios have it (what obs_bridge observes)"
            )
        pr = self.procedural
        if pr is not None and pr.opponents is not None:
            pool = {sq.type for sq in self.opponents}
            missing = sorted(set(pr.opponents.types) - pool)
            if missing:
                raise ConfigError(
                    f"procedural.opponents.types {missing} have no squad in 'opponents' "
                    f"(the pool: {sorted(pool)})"
                )
            kinds = [self.unit_types[t].kind for t in pr.opponents.types]
            if len(set(kinds)) != len(kinds):
                raise ConfigError(
                    "procedural.opponents.types: two types share a kind, but the observation "
                    "tells units apart by kind (ugv / uav) only"
                )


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
