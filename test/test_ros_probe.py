"""Probe.wait_for serves every callback that comes due between two evaluations of its predicate,
so an expensive predicate cannot starve the messages it waits on."""

from __future__ import annotations

import os

from std_msgs.msg import Int32

from ivrl_ros.nodes import procs
from ivrl_ros.nodes.probe import Probe

N = 300


def test_wait_for_evaluates_its_predicate_per_poll_not_per_callback():
    p = Probe("probe_test", domain_id=procs.unique_domain_id(os.getpid() + 71))
    try:
        got = p.listen("/probe_test/burst", Int32, 1000)
        p.publisher("/probe_test/burst", Int32, 1000)
        p.wait_subscribed("/probe_test/burst")
        for i in range(N):
            p.publish("/probe_test/burst", Int32(data=i))
        evaluations = []

        def all_arrived() -> bool:
            evaluations.append(len(got))
            return len(got) == N

        p.wait_for(all_arrived, 60, f"{N} messages")
        assert [m.data for m in got] == list(range(N))
        # one evaluation per callback would be >= N; per 50 ms poll it is a few dozen at most
        assert len(evaluations) < N // 3, len(evaluations)
        assert any(b - a > 1 for a, b in zip(evaluations, evaluations[1:]))  # several per poll
    finally:
        p.close()
