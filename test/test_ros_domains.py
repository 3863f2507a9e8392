"""procs.claim_domain_id: parallel runs on one machine get distinct ROS domain ids (ids derived
from pids alone collided and two graphs cross-talked), and a claim ends with its process."""

from __future__ import annotations

import subprocess
import sys

from ivrl_ros.nodes import procs

START = 4242


def _claim_in_another_process() -> int:
    code = f"from ivrl_ros.nodes import procs; print(procs.claim_domain_id({START}))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return int(out.stdout)


def test_claimed_ids_are_distinct_across_processes_and_end_with_the_process():
    mine = procs.claim_domain_id(START)
    try:
        assert 1 <= mine <= 100
        theirs = _claim_in_another_process()  # the same start: it must step past mine
        assert theirs != mine and 1 <= theirs <= 100
        assert _claim_in_another_process() == theirs  # the first one exited: its claim ended
        second = procs.claim_domain_id(START)  # a second claim here: not the one held
        assert second != mine
        procs.release_domain_id(second)
    finally:
        procs.release_domain_id(mine)
    assert _claim_in_another_process() == mine  # released: free again
