"""Finding 6 of issue 9: the assembler dropped finished, fault-free episodes as "incomplete: no
terminal step result received" when a ~2 s update let more than 8 episodes open at once, and
``EpisodeAssembler.closed`` grew without bound. Replayed here with the order in which the
trainer's executor drains its per-topic queues after an update."""

from __future__ import annotations

import dataclasses
from collections import defaultdict

import pytest
from test_ros_contract import _asm, _play

TOPIC_ORDER = ("obs", "action", "needs", "utility", "state", "step")  # /arena/step drained last


def _episodes(n: int):
    """``n`` played episodes (their records relabelled 0..n-1) and the env info."""
    out = []
    for e in range(n):
        info, recs, _ = _play(seed=e % 3)
        out.append([(k, i, dataclasses.replace(r, episode=e)) for k, i, r in recs])
    return info, out


def test_no_finished_fault_free_episode_is_dropped_across_an_update_stall():
    info, eps = _episodes(16)
    asm = _asm(info, grace_s=3.0)  # the trainer's defaults (grace_seconds 3, max_open 64)
    done, drops, now = [], [], 0.0

    def poll():
        d, x = asm.poll(now)
        done.extend(d), drops.extend(x)

    # live: the first 3 episodes arrive in step order while the trainer polls every 0.1 s
    for recs in eps[:3]:
        for k, i, r in recs:
            now += 0.0002
            (getattr(asm, f"add_{k}")(r, now) if i is None else getattr(asm, f"add_{k}")(i, r, now))
            if int(now * 10) != int((now - 0.0002) * 10):
                poll()
    # a 2.5 s update: the arena plays on, 13 more episodes queue up topic by topic
    queues = defaultdict(list)
    for recs in eps[3:]:
        for k, i, r in recs:
            queues[k].append((i, r))
    now += 2.5
    poll()  # the timer fires right after the update, before any queued record is read
    for k in TOPIC_ORDER:  # then each subscription's queue is drained, polled in between
        for n, (i, r) in enumerate(queues[k]):
            now += 0.00005
            (getattr(asm, f"add_{k}")(r, now) if i is None else getattr(asm, f"add_{k}")(i, r, now))
            if n % 2000 == 0:
                poll()
    now += 0.1
    poll()
    assert drops == []  # before: "incomplete: no terminal step result received" for most
    assert sorted(ep.episode for ep in done) == list(range(16))


def test_never_ended_episode_is_dropped_with_a_reason_only_when_idle():
    info, eps = _episodes(2)
    asm = _asm(info, idle_s=30.0)
    for k, i, r in eps[0]:
        if k != "step" or not r.done:  # the terminal step result is lost
            (getattr(asm, f"add_{k}")(r, 0.0) if i is None else getattr(asm, f"add_{k}")(i, r, 0.0))
    assert asm.poll(29.0) == ([], [])
    done, drops = asm.poll(31.0)
    assert done == [] and drops == [(0, "incomplete: no terminal step result; no record for 30s")]


def test_open_episodes_are_bounded_with_a_logged_reason():
    info, eps = _episodes(1)
    asm = _asm(info, max_open=4)
    for e in range(6):  # 6 episodes that each got only their first observation
        k, i, r = next((k, i, r) for k, i, r in eps[0] if k == "obs")
        asm.add_obs(i, dataclasses.replace(r, episode=e), 0.0)
    done, drops = asm.poll(0.0)
    assert [d[0] for d in drops] == [0, 1] and all("overflow" in d[1] for d in drops)
    assert len(asm.open) == 4 and asm.dropped["overflow"] == 2


@pytest.mark.parametrize("n", [5000])
def test_closed_set_stays_bounded_over_a_long_run(n):
    info, eps = _episodes(1)
    asm = _asm(info, max_open=8)
    obs = next((i, r) for k, i, r in eps[0] if k == "obs")
    for e in range(n):
        asm.add_obs(obs[0], dataclasses.replace(obs[1], episode=e), 0.0)
        asm._drop(e, "incomplete", "test")
        assert len(asm.closed) <= 4 * 8
    # everything closed stays closed: late records of an old episode are ignored
    asm.add_obs(obs[0], dataclasses.replace(obs[1], episode=3), 0.0)
    assert asm.is_closed(3) and 3 not in asm.open
