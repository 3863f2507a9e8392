"""central_trainer's per-update learning metrics (``episodes.assembled_update_metrics``) on
hand-made assembled episodes: outcomes, returns, lengths, needs means, the arenas' own win rate
and the policy lag, each against a value computed by hand."""

from __future__ import annotations

import numpy as np
import pytest

from ivrl_ros.learning.episodes import assembled_update_metrics, batch_from_episodes
from ivrl_ros.nodes.assembler import Episode

N, D, A, S, K = 2, 3, 4, 5, 2


def _episode(versions: list[list[int]], won: bool, kills: int, reward: float) -> Episode:
    T = len(versions)
    return Episode(
        episode=0,
        obs=np.zeros((T + 1, N, D), np.float32),
        state=np.zeros((T + 1, S), np.float32),
        avail=np.ones((T + 1, N, A), np.float32),
        actions=np.ones((T, N), np.int64),
        needs_w=np.tile(np.array([0.25, 0.75], np.float32), (T, N, 1)),
        utilities=np.zeros((T, N, K), np.float32),
        extrinsic=np.full(T, reward, np.float32),
        terminated=np.eye(1, T, T - 1, dtype=np.float32)[0],
        versions=np.array(versions, np.int64),
        battle_won=won,
        enemies_killed=kills,
        allies_dead=0,
        episode_limit=False,
    )


def test_update_metrics_of_assembled_episodes_by_hand():
    episodes = [
        _episode([[4, 4], [4, -1], [3, 4]], True, 2, 1.0),  # oldest acting policy 3
        _episode([[4, 4], [4, 4]], False, 0, 0.5),  # acted with the trained policy 4
        _episode([[-1, -1]], False, 1, 0.0),  # only substituted no-ops: no lag
    ]
    ends = [{"battle_won": True}, {"battle_won": False}, {"event": "end"}, {"battle_won": True}]
    m = assembled_update_metrics(batch_from_episodes(episodes), episodes, 5, N, ["a", "b"], ends)
    assert m["win_rate"] == pytest.approx(1 / 3)
    assert m["kills_per_unit"] == pytest.approx((2 + 0 + 1) / 3 / N)
    assert m["ext_return"] == pytest.approx((3.0 + 1.0 + 0.0) / 3)
    assert m["ep_len"] == pytest.approx((3 + 2 + 1) / 3)
    assert m["needs_w"] == pytest.approx({"a": 0.25, "b": 0.75})
    assert m["arena_episodes"] == 4 and m["arena_win_rate"] == pytest.approx(0.5)
    assert m["policy_lag"] == pytest.approx((1 + 0 + 0) / 3)  # version 5 trained policy 4
    assert (
        assembled_update_metrics(
            batch_from_episodes(episodes[1:2]), episodes[1:2], 5, N, ["a", "b"], []
        )["arena_win_rate"]
        is None
    )  # no arena episode ended since the last update
