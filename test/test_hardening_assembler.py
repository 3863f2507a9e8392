"""The trainer's episode assembler under hostile or unlucky input, without ROS processes: an
update stall must not drop finished episodes, memory stays bounded, and a flood of forged
episode ids (any id, any number) never opens, displaces or closes a real episode: only episodes
the arena announced on ``/arena/episode`` are assembled."""

from __future__ import annotations

import dataclasses
from collections import defaultdict

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_ros_contract import _asm, _play

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes.assembler import MAX_AHEAD, UnannouncedEpisode

TOPIC_ORDER = ("obs", "action", "needs", "utility", "state", "step")  # /arena/step drained last


def _episodes(n: int, first: int = 0):
    """``n`` played episodes (their records relabelled first..first+n-1) and the env info."""
    out = []
    for e in range(first, first + n):
        info, recs, _ = _play(seed=e % 3)
        out.append([(k, i, dataclasses.replace(r, episode=e)) for k, i, r in recs])
    return info, out


def _add(asm, k, i, r, now):
    return getattr(asm, f"add_{k}")(r, now) if i is None else getattr(asm, f"add_{k}")(i, r, now)


def test_no_finished_fault_free_episode_is_dropped_across_an_update_stall():
    info, eps = _episodes(16)
    asm = _asm(info, grace_s=3.0)  # the trainer's defaults (grace_seconds 3, max_open 64)
    done, drops, now = [], [], 0.0

    def poll():
        d, x = asm.poll(now)
        done.extend(d), drops.extend(x)

    # live: the first 3 episodes arrive in step order while the trainer polls every 0.1 s
    for e, recs in enumerate(eps[:3]):
        asm.announce(e, now)
        for k, i, r in recs:
            now += 0.0002
            _add(asm, k, i, r, now)
            if int(now * 10) != int((now - 0.0002) * 10):
                poll()
    # a 2.5 s update: the arena plays on, 13 more episodes queue up topic by topic (their
    # start events on /arena/episode are read first: the trainer subscribes to it first)
    queues = defaultdict(list)
    for recs in eps[3:]:
        for k, i, r in recs:
            queues[k].append((i, r))
    now += 2.5
    poll()  # the timer fires right after the update, before any queued record is read
    for e in range(3, 16):
        asm.announce(e, now)
    for k in TOPIC_ORDER:  # then each subscription's queue is drained, polled in between
        for n, (i, r) in enumerate(queues[k]):
            now += 0.00005
            _add(asm, k, i, r, now)
            if n % 2000 == 0:
                poll()
    now += 0.1
    poll()
    assert drops == []  # before: "incomplete: no terminal step result received" for most
    assert sorted(ep.episode for ep in done) == list(range(16))


def test_never_ended_episode_is_dropped_with_a_reason_only_when_idle():
    info, eps = _episodes(2)
    asm = _asm(info, idle_s=30.0)
    asm.announce(0, 0.0)
    for k, i, r in eps[0]:
        if k != "step" or not r.done:  # the terminal step result is lost
            _add(asm, k, i, r, 0.0)
    assert asm.poll(29.0) == ([], [])
    done, drops = asm.poll(31.0)
    assert done == [] and drops == [(0, "incomplete: no terminal step result; no record for 30s")]


def test_open_episodes_are_bounded_with_a_logged_reason():
    info, eps = _episodes(1)
    asm = _asm(info, max_open=4)
    for e in range(6):  # 6 announced episodes that each got only their first observation
        asm.announce(e, 0.0)
        k, i, r = next((k, i, r) for k, i, r in eps[0] if k == "obs")
        asm.add_obs(i, dataclasses.replace(r, episode=e), 0.0)
    done, drops = asm.poll(0.0)
    assert [d[0] for d in drops] == [0, 1] and all("overflow" in d[1] for d in drops)
    assert len(asm.open) == 4 and asm.dropped["overflow"] == 2


@pytest.mark.parametrize("n", [5000])
def test_closed_and_announced_stay_bounded_over_a_long_run(n):
    info, eps = _episodes(1)
    asm = _asm(info, max_open=8)
    obs = next((i, r) for k, i, r in eps[0] if k == "obs")
    for e in range(n):
        asm.announce(e, 0.0)
        asm.add_obs(obs[0], dataclasses.replace(obs[1], episode=e), 0.0)
        asm._drop(e, "incomplete", "test")
        assert len(asm.closed) <= 4 * 8 and len(asm.announced) <= 4 * 8
    # a recently closed episode stays closed: its late records are ignored
    asm.add_obs(obs[0], dataclasses.replace(obs[1], episode=n - 3), 0.0)
    assert asm.is_closed(n - 3) and n - 3 not in asm.open
    # one closed long ago is no longer remembered: its records are refused, not reopened
    with pytest.raises(UnannouncedEpisode, match="never started"):
        asm.add_obs(obs[0], dataclasses.replace(obs[1], episode=3), 0.0)
    assert 3 not in asm.open


def _forged(recs, episode):
    """The obs / action / needs records of ``recs`` relabelled as ``episode``."""
    return [
        (k, i, dataclasses.replace(r, episode=episode))
        for k, i, r in recs
        if k in ("obs", "action", "needs")
    ]


def test_a_flood_of_forged_episode_ids_is_refused_and_real_episodes_still_complete():
    """The flood of the issue: ~5,000 obs / action / needs records with episode ids from
    1,000,000 up. Before, they opened episodes, the overflow dropped the real one first and
    closing it raised the floor above every later real episode: learning stopped silently."""
    info, real = _episodes(3)
    asm = _asm(info)  # max_open 64
    forged = [r for e in range(1_000_000, 1_000_120) for r in _forged(real[0][:60], e)]
    assert len(forged) >= 5000
    asm.announce(0, 0.0)
    done, refused = [], 0
    for n, (k, i, r) in enumerate(real[0]):
        _add(asm, k, i, r, 0.0)
        for fk, fi, fr in forged[n * 20 : n * 20 + 20]:  # interleaved with the real stream
            with pytest.raises(UnannouncedEpisode, match="which the arena never started"):
                _add(asm, fk, fi, fr, 0.0)
            refused += 1
        done += asm.poll(0.0)[0]
    assert asm.rejected["unannounced"] == refused >= 5000
    assert set(asm.open) <= {0} and asm.dropped == {}
    for e in (1, 2):  # every later real episode is still assembled
        asm.announce(e, 1.0)
        for k, i, r in real[e]:
            _add(asm, k, i, r, 1.0)
        done += asm.poll(1.0)[0]
    assert [ep.episode for ep in done] == [0, 1, 2] and asm.dropped == {}


def test_steps_beyond_the_episode_limit_are_refused():
    info, real = _episodes(1)
    asm = _asm(info, max_steps=info["episode_limit"])
    asm.announce(0, 0.0)
    k, i, r = next((k, i, r) for k, i, r in real[0] if k == "obs")
    with pytest.raises(tc.ContractError, match=f"beyond the episode limit {info['episode_limit']}"):
        asm.add_obs(i, dataclasses.replace(r, step=info["episode_limit"] + 1), 0.0)
    assert asm.open == {}


def test_records_before_the_first_start_and_of_the_next_episode():
    info, real = _episodes(2)
    asm = _asm(info)
    k, i, r = next((k, i, r) for k, i, r in real[0] if k == "obs")
    with pytest.raises(UnannouncedEpisode, match="no episode start seen yet") as err:
        asm.add_obs(i, r, 0.0)  # joined mid-episode
    assert err.value.before_start and asm.rejected["before_start"] == 1
    asm.announce(0, 0.0)
    # the next episode's first records may overtake its start event
    for k, i, r in real[1]:
        _add(asm, k, i, r, 0.0)
    asm.announce(1, 0.0)
    assert [ep.episode for ep in asm.poll(0.0)[0]] == [1]
    beyond = 1 + 1 + MAX_AHEAD + 1  # past the current + 1 and the parking window: refused
    with pytest.raises(UnannouncedEpisode, match="which the arena never started"):
        asm.add_obs(i, dataclasses.replace(r, episode=beyond), 0.0)
    assert beyond not in asm.open


def test_records_that_overtake_their_starts_by_several_episodes_wait_for_them():
    """A trainer busy with an update reads a backlog: records of episodes 2..7 before their
    starts (DDS orders nothing across topics; a lost start is re-sent only at the writer's next
    heartbeat). Before, every one was refused as forged and the six episodes were lost."""
    info, eps = _episodes(8)
    asm = _asm(info, idle_s=30.0)
    asm.announce(0, 0.0)
    for e in range(2, 8):
        for k, i, r in eps[e]:
            _add(asm, k, i, r, 1.0)  # parked, not refused
    assert asm.rejected == {} and sorted(asm.open) == list(range(2, 8))
    assert asm.poll(2.0) == ([], [])  # complete, but not emitted before their starts
    for e in range(1, 7):
        asm.announce(e, 3.0)
    done, drops = asm.poll(3.0)  # 7 is the one after the current (6): admitted like any next
    assert [ep.episode for ep in done] == [2, 3, 4, 5, 6, 7] and drops == []


def test_parked_records_whose_start_never_comes_are_dropped_after_idle_s():
    info, eps = _episodes(4)
    asm = _asm(info, idle_s=30.0)
    asm.announce(0, 0.0)
    for k, i, r in eps[3]:
        _add(asm, k, i, r, 1.0)
    assert asm.poll(30.9) == ([], []) and 3 in asm.open  # still waiting
    done, drops = asm.poll(31.1)
    assert (
        done == [] and [e for e, _ in drops] == [3] and "no start on /arena/episode" in drops[0][1]
    )
    assert asm.dropped == {"unannounced": 1} and asm.open == {}


def test_a_restarted_arena_numbers_its_episodes_again():
    info, eps = _episodes(3, first=0)
    asm = _asm(info)
    for e in (0, 1):
        asm.announce(e, 0.0)
        for k, i, r in eps[e]:
            _add(asm, k, i, r, 0.0)
    asm.announce(2, 0.0)
    asm.add_obs(*next((i, r) for k, i, r in eps[2] if k == "obs"), 0.0)  # then the arena dies
    assert [ep.episode for ep in asm.poll(0.0)[0]] == [0, 1]
    drops = asm.announce(0, 5.0)  # a fresh arena starts again at episode 0
    assert drops == [(2, "incomplete: the arena restarted its episode numbering at 0")]
    for k, i, r in eps[0]:
        _add(asm, k, i, r, 5.0)
    assert [ep.episode for ep in asm.poll(5.0)[0]] == [0]


@pytest.mark.slow
@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    ids=st.lists(
        st.one_of(st.integers(0, tc.FLOAT_INT_LIMIT - 1), st.integers(0, 6)),
        min_size=1,
        max_size=60,
    ),
    where=st.lists(st.integers(0, 10_000), min_size=1, max_size=60),
)
def test_forged_ids_anywhere_never_cost_a_real_episode(ids, where):
    """Forged observations with any episode id (random or near the real ones), anywhere in the
    real stream: every real episode is still emitted and none is dropped."""
    info, real = _episodes(3)
    forged_obs = [(k, i, r) for k, i, r in real[0] if k == "obs"]
    stream = []
    for e, recs in enumerate(real):
        stream += [("start", e, None)] + recs
    for n, (e, at) in enumerate(zip(ids, where)):
        k, i, r = forged_obs[n % len(forged_obs)]
        stream.insert(at % (len(stream) + 1), (k, i, dataclasses.replace(r, episode=e)))
    asm = _asm(info, max_steps=info["episode_limit"])
    done = []
    for k, i, r in stream:
        if k == "start":
            asm.announce(i, 0.0)
            continue
        try:
            _add(asm, k, i, r, 0.0)
        except tc.ContractError:
            pass
        done += asm.poll(0.0)[0]
    done += asm.poll(0.0)[0]
    assert sorted(ep.episode for ep in done) == [0, 1, 2] and asm.dropped == {}
