"""Need categories, their unit amounts and the character presets (``config/needs.yaml``).

A scenario's env emits per agent per step raw need quantities (e.g. fraction of own health lost);
dividing by the category's *unit* gives the utility u_i,t[k] (so ~1 means "one unit of that need
this step"). A character is a fixed weight vector over the categories (on the simplex).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

from sim.config import ConfigError, from_dict, load_yaml
from sim.paths import CONFIG_DIR

NEEDS_PATH = CONFIG_DIR / "needs.yaml"


@dataclass
class NeedsProfileConfig:
    categories: list[str]
    """need category names, in utility-vector order"""
    units: dict[str, float]
    """raw amount that makes one utility unit, per category"""
    characters: dict[str, dict[str, float]]
    """character name -> weight per category (non-negative, sums to 1)"""
    death_penalty: float = 1.0
    """extra raw 'safety' loss on the step a robot dies (fraction of a full health bar)"""
    energy_reserve: float = 1.0
    """'energy' (mission): the battery level below which the need is felt. The raw energy
    quantity is the reduction of the homeostatic drive D(b) = max(0, energy_reserve - b)
    (Keramati & Gutkin 2014): D(b_t) - D(b_t+1). 1.0 makes it the plain battery change
    b_t+1 - b_t; below 1 a robot above its reserve feels no cost in using its battery."""


@dataclass
class NeedsFileConfig:
    profiles: dict[str, NeedsProfileConfig]
    scenarios: dict[str, str]
    """scenario name -> profile name"""


@dataclass(frozen=True)
class Needs:
    """The needs profile a scenario uses."""

    profile: str
    categories: tuple[str, ...]
    units: np.ndarray  # float32 (K,), in category order
    characters: dict[str, np.ndarray] = field(default_factory=dict)  # name -> float32 (K,)
    death_penalty: float = 1.0
    energy_reserve: float = 1.0

    @property
    def n_needs(self) -> int:
        return len(self.categories)


def _build(name: str, cfg: NeedsProfileConfig) -> Needs:
    cats = tuple(cfg.categories)
    if len(set(cats)) != len(cats) or not cats:
        raise ConfigError(f"needs profile {name}: categories must be unique and non-empty")
    if set(cfg.units) != set(cats):
        raise ConfigError(
            f"needs profile {name}: units keys {sorted(cfg.units)} != categories {list(cats)}"
        )
    units = np.array([cfg.units[c] for c in cats], dtype=np.float32)
    if np.any(units <= 0):
        raise ConfigError(f"needs profile {name}: units must be > 0")
    chars = {}
    for cname, w in cfg.characters.items():
        unknown = sorted(set(w) - set(cats))
        if unknown:
            raise ConfigError(
                f"needs profile {name}: character {cname}: unknown categories {unknown}"
            )
        vec = np.array([w.get(c, 0.0) for c in cats], dtype=np.float32)
        if np.any(vec < 0) or abs(float(vec.sum()) - 1.0) > 1e-4:
            raise ConfigError(
                f"needs profile {name}: character {cname} weights must be >= 0 and sum to 1"
            )
        chars[cname] = vec
    if not 0.0 < cfg.energy_reserve <= 1.0:
        raise ConfigError(
            f"needs profile {name}: energy_reserve must be in (0, 1], got {cfg.energy_reserve}"
        )
    return Needs(name, cats, units, chars, float(cfg.death_penalty), float(cfg.energy_reserve))


@cache
def _load_file(path: str) -> tuple[dict[str, Needs], dict[str, str]]:
    cfg = from_dict(NeedsFileConfig, load_yaml(path), "needs")
    profiles = {k: _build(k, v) for k, v in cfg.profiles.items()}
    for scen, prof in cfg.scenarios.items():
        if prof not in profiles:
            raise ConfigError(f"needs: scenario {scen} uses unknown profile {prof!r}")
    return profiles, dict(cfg.scenarios)


def load_profile(profile: str, path: str | Path = NEEDS_PATH) -> Needs:
    profiles, _ = _load_file(str(path))
    if profile not in profiles:
        raise ConfigError(f"needs: unknown profile {profile!r}; known {sorted(profiles)}")
    return profiles[profile]


def load_needs(scenario_name: str, path: str | Path = NEEDS_PATH) -> Needs:
    """The needs profile of ``scenario_name``: ``.categories``, ``.units`` (float32 (K,)),
    ``.characters`` ({'coward'|'neutral'|'reckless': float32 (K,) weights})."""
    profiles, scen = _load_file(str(path))
    if scenario_name not in scen:
        raise ConfigError(f"needs: no profile for scenario {scenario_name!r}; known {sorted(scen)}")
    return profiles[scen[scenario_name]]
