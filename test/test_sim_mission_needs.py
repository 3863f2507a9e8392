"""The mission's energy need: the reduction of a homeostatic battery drive (sim.needs
energy_reserve); reserve 1 is the plain battery change."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import sim
from sim.config import ConfigError
from sim.needs import NeedsProfileConfig, _build


def _energy_and_battery(reserve: float, seed: int = 3):
    """(energy utilities (T, A), battery before each step (T+1, A), alive before (T, A), the
    energy unit) of one random-policy episode of cooperative_mission with the energy reserve set to ``reserve``."""
    # low starting batteries: the robots drain below the reserve and charge back above it
    env = sim.make_env("cooperative_mission", seed=seed, mission={"start_battery": [0.15, 0.5]})
    env.needs = dataclasses.replace(env.needs, energy_reserve=reserve)
    k = env.needs.categories.index("energy")
    rng = np.random.default_rng(seed)
    env.reset()
    energy, battery, alive = [], [], []
    term = False
    while not term:
        battery.append(env.battery.copy())
        alive.append(env.get_avail_actions()[:, 1:].any(-1))
        av = env.get_avail_actions()
        _, term, _ = env.step(np.argmax(rng.random(av.shape) * av, axis=1))
        energy.append(env.get_utilities()[:, k].copy())
    battery.append(env.battery.copy())
    return np.array(energy), np.array(battery), np.array(alive), float(env.needs.units[k])


def test_energy_is_the_drive_reduction_below_the_reserve():
    energy, bat, alive, unit = _energy_and_battery(0.3)
    drive = np.maximum(0.0, 0.3 - bat)  # (T+1, A)
    expect = (drive[:-1] - drive[1:]) * alive / unit
    np.testing.assert_allclose(energy, expect, atol=1e-5)
    above = (bat[:-1] > 0.3) & (bat[1:] > 0.3)
    assert above.any() and (energy[above] == 0).all()  # no cost above the reserve
    assert (energy < 0).any() and (energy > 0).any()  # drained below it, charged


def test_reserve_one_is_the_battery_change_and_leaves_the_dynamics():
    e1, bat1, alive1, unit = _energy_and_battery(1.0)
    np.testing.assert_allclose(e1, (bat1[1:] - bat1[:-1]) * alive1 / unit, atol=1e-5)
    _, bat3, _, _ = _energy_and_battery(0.3)
    np.testing.assert_array_equal(bat1, bat3)  # utilities only, same episode


@pytest.mark.parametrize("reserve", [0.0, 1.5])
def test_energy_reserve_out_of_range_is_an_error(reserve):
    cfg = NeedsProfileConfig(
        categories=["team", "energy"],
        units={"team": 0.2, "energy": 0.05},
        characters={},
        energy_reserve=reserve,
    )
    with pytest.raises(ConfigError, match="energy_reserve"):
        _build("mission", cfg)
