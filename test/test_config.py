"""The strict config loader: typos and wrong types are errors that name the offending key."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from sim.config import ConfigError, apply_overrides, from_dict


@dataclass
class Inner:
    lr: float = 5e-4
    clip: float | None = 10.0


@dataclass
class Outer:
    name: str = "x"
    steps: int = 10
    mode: Literal["lockstep", "free"] = "lockstep"
    inner: Inner = field(default_factory=Inner)
    sizes: list[int] = field(default_factory=lambda: [64])


def test_round_trip_with_nested_and_coercion() -> None:
    cfg = from_dict(Outer, {"steps": 3, "inner": {"lr": 1}, "sizes": [1, 2]})
    assert cfg.steps == 3 and cfg.inner.lr == 1.0 and isinstance(cfg.inner.lr, float)
    assert cfg.sizes == [1, 2] and cfg.mode == "lockstep"


@pytest.mark.parametrize(
    "data, fragment",
    [
        ({"stpes": 3}, "unknown key(s) ['stpes']"),
        ({"inner": {"lrr": 1.0}}, "inner: unknown key(s) ['lrr']"),
        ({"steps": "3"}, "steps: expected an integer"),
        ({"steps": True}, "steps: expected an integer"),
        ({"mode": "fast"}, "mode: 'fast' is not one of"),
        ({"sizes": [1, "a"]}, "sizes[1]: expected an integer"),
        ({"inner": 3}, "inner: expected a mapping"),
    ],
)
def test_bad_config_is_a_specific_error(data: dict, fragment: str) -> None:
    with pytest.raises(ConfigError) as err:
        from_dict(Outer, data)
    assert fragment in str(err.value)


def test_overrides_parse_yaml_values() -> None:
    data = apply_overrides({}, ["inner.lr=0.01", "steps=7", "inner.clip=null"])
    cfg = from_dict(Outer, data)
    assert cfg.inner.lr == 0.01 and cfg.steps == 7 and cfg.inner.clip is None
    with pytest.raises(ConfigError, match="expected key=value"):
        apply_overrides({}, ["steps"])
