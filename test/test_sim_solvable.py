"""Every scenario is solvable by its scripted heuristic and not by random valid actions; the
procedural combat scenarios and the asymmetric mirrors (outnumbered / outgunned, like SMAC's 5m_vs_6m) are hard: the heuristic wins
some fights and loses others, so learned policies have room to separate.

Run with ``-s`` to see the measured rates.
"""

from __future__ import annotations

import numpy as np
import pytest

import sim

pytestmark = pytest.mark.timeout(120)

EPISODES = 20
SEED = 2024


def win_rate(name, policy, episodes=EPISODES, seed=SEED):
    env = sim.make_env(name, seed=seed)
    rng = np.random.default_rng(seed)
    wins = 0
    kills = 0
    for _ in range(episodes):
        env.reset()
        term = False
        while not term:
            if policy is None:
                av = env.get_avail_actions()
                a = np.array([rng.choice(np.flatnonzero(row)) for row in av])
            else:
                a = policy(env)
                assert env.get_avail_actions()[np.arange(env.n_agents), a].all()
            _, term, info = env.step(a)
        wins += info["battle_won"]
        kills += info["enemies_killed"]
    return wins / episodes, kills / episodes


PROCEDURAL = {"procedural_melee", "procedural_long_range"}
"""drawn per episode (sim.scenarios.procedural): the heuristic must win 30-80% (some draws are
lost fights), random play under 5%, over 100 episodes (measured at seed 2024: melee 76%, long
range 70%, random 0% on both)"""

ASYMMETRIC = {"outnumbered_long_range"}
"""the hard mirrors: the heuristic must win 35-80% (the issue's 40-70% band, widened by the
~0.06 standard error of 60 episodes), random play (almost) never"""


@pytest.mark.parametrize("name", sim.SCENARIOS)
def test_heuristic_wins_random_loses(name):
    episodes = 100 if name in PROCEDURAL else 60 if name in ASYMMETRIC else EPISODES
    h, hk = win_rate(name, sim.heuristic_policy(name), episodes)
    r, rk = win_rate(name, None, episodes)
    print(
        f"\n{name}: heuristic win {h:.0%} (kills {hk:.1f}), random win {r:.0%} (kills {rk:.1f}) "
        f"over {episodes} episodes, seed {SEED}"
    )
    if name in PROCEDURAL:
        assert 0.3 <= h <= 0.8
        assert r < 0.05
    elif name in ASYMMETRIC:
        assert 0.35 <= h <= 0.8
        assert r <= 0.05
    else:
        assert h >= 0.6
        assert r <= 0.2
