"""Benchmark: the main job across three test hosts (network namespaces), as on a real network.

    sudo PYTHONPATH=. python bench/multihost.py [--duration 180] [--multicast] [--scenario ...]

Builds three hosts (``test/netns_lab.py``: a bridge, one namespace and address per host, DDS over
UDP only, nothing outside them addressed) on a switch that drops multicast, with
``ROS_STATIC_PEERS`` listing every host (``--multicast``: multicast discovery instead), and runs
the main job's nodes with its settings (scripts/demo.sh: ``central_trainer`` IVDAC-mix with
V-trace, max_policy_lag 4, ``lr=0.001``, 4 episodes per update) on host ``trainer``, one ``agent_node`` per robot on host ``robots``,
``arena_node`` on host ``arena``. A watcher on the trainer's host records every episode end and
every update's metrics. After ``--duration`` seconds it prints episodes and episodes/s, the win
rate over the last 100 episodes, dropped episodes by reason, updates and the last policy
version, fallback actions, and whether every robot hot-swapped to the trainer's versions. The
namespaces are deleted at the end (also on error).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

import sim  # noqa: E402
from ivrl_ros.nodes import procs  # noqa: E402


def watch(out: Path, duration: float) -> int:
    """Inside the trainer's namespace: append every /arena/episode end and /trainer/metrics
    line to ``out`` (JSON lines) for ``duration`` seconds."""
    from std_msgs.msg import String

    from ivrl_ros.nodes import contract as tc
    from ivrl_ros.nodes import qos
    from ivrl_ros.nodes.probe import Probe

    probe = Probe("multihost_watch")
    with open(out, "a") as f:

        def keep(kind):
            def cb(m):
                d = json.loads(m.data)
                if kind == "metrics" or d.get("event") == "end":
                    f.write(json.dumps({"kind": kind, "t": time.monotonic(), **d}) + "\n")
                    f.flush()

            return cb

        probe.listen(tc.ARENA_EPISODE, String, qos.EVENTS_QOS, keep("episode"))
        probe.listen(tc.TRAINER_METRICS, String, qos.EVENTS_QOS, keep("metrics"))
        end = time.monotonic() + duration
        while time.monotonic() < end:
            probe.executor.spin_once(timeout_sec=0.1)
    probe.close()
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=180.0)
    ap.add_argument("--scenario", default=sim.DEFAULT_SCENARIO)
    ap.add_argument(
        "--multicast",
        action="store_true",
        help="multicast discovery (default: a switch that drops multicast + static peers)",
    )
    ap.add_argument("--algo-overrides", default="lr=0.001", help="as scripts/demo.sh")
    ap.add_argument("--batch-episodes", type=int, default=4, help="as scripts/demo.sh")
    ap.add_argument("--watch", nargs=2, metavar=("OUT", "SECONDS"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.watch:
        return watch(Path(a.watch[0]), float(a.watch[1]))

    from netns_lab import NetnsLab, netns_unavailable, node_env

    reason = netns_unavailable()
    if reason:
        raise SystemExit(f"bench/multihost: {reason}")
    names = sim.make_env(a.scenario).get_env_info()["agent_names"]
    lab = NetnsLab(["arena", "robots", "trainer"], net=3, multicast=a.multicast)
    domain = procs.unique_domain_id(os.getpid() + 41)
    env = node_env(domain, "SUBNET", [] if a.multicast else list(lab.ip.values()))
    started: dict[str, subprocess.Popen] = {}
    tmp = Path(tempfile.mkdtemp(prefix="ivrl_multihost_"))
    logs, events = tmp / "logs", tmp / "events.jsonl"
    logs.mkdir()

    def start(name: str, host: str, cmd: list[str]) -> None:
        started[name] = procs.spawn(
            lab.exec_prefix(host) + cmd, env, logs / f"{name}.log", cwd=str(ROOT)
        )

    variant = "multicast" if a.multicast else "multicast dropped, ROS_STATIC_PEERS"
    print(
        f"main job across 3 hosts ({variant}): {a.scenario}, {len(names)} robots, "
        f"{a.duration:.0f} s, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}",
        flush=True,
    )
    try:
        start(
            "watch",
            "trainer",
            [
                sys.executable,
                str(Path(__file__).resolve()),
                "--watch",
                str(events),
                str(a.duration + 60),
            ],
        )
        start(
            "trainer",
            "trainer",
            procs.module_cmd(
                "central_trainer",
                "--ros-args",
                "-p",
                f"scenario:={a.scenario}",
                "-p",
                f"checkpoint_path:={tmp / 'checkpoint.pt'}",
                "-p",
                f"algo_overrides:={a.algo_overrides}",
                "-p",
                f"batch_episodes:={a.batch_episodes}",
            ),
        )
        for r in names:
            start(r, "robots", procs.module_cmd("agent_node", "--ros-args", "-r", f"__ns:=/{r}"))
        start(
            "arena",
            "arena",
            procs.module_cmd(
                "arena_node",
                "--ros-args",
                "-p",
                f"scenario:={a.scenario}",
                "-p",
                "wait_for_trainer:=true",
                "-p",
                "wait_for_agents:=60.0",
            ),
        )
        t0 = time.monotonic()
        while time.monotonic() - t0 < a.duration:
            dead = {n: p.returncode for n, p in started.items() if p.poll() is not None}
            if dead:
                raise SystemExit(f"nodes exited: {dead}; logs in {logs}")
            time.sleep(1.0)  # a fixed-length run: nothing to synchronise with
    finally:
        procs.stop(list(started.values()))
        lab.close()
    rows = [json.loads(line) for line in events.read_text().splitlines() if line.strip()]
    eps = [r for r in rows if r["kind"] == "episode"]
    mets = [r for r in rows if r["kind"] == "metrics"]
    if not eps:
        raise SystemExit(f"no episode ended; logs in {logs}")
    span = max(eps[-1]["t"] - eps[0]["t"], 1e-9)
    last = eps[-100:]
    m = mets[-1] if mets else {}
    dropped = m.get("dropped", {})
    swapped = [
        r for r in names if "hot-swapped to policy version" in (logs / f"{r}.log").read_text()
    ]
    print(
        f"  episodes {len(eps)} ({(len(eps) - 1) / span:.2f}/s after the first), "
        f"env steps {sum(e['steps'] for e in eps)}, first episode end "
        f"{eps[0]['t'] - t0:.0f} s after start",
        flush=True,
    )
    print(
        f"  win rate over the last {len(last)} episodes "
        f"{sum(bool(e['battle_won']) for e in last) / len(last):.2f} "
        f"(all: {sum(bool(e['battle_won']) for e in eps) / len(eps):.2f})"
    )
    print(
        f"  updates {m.get('updates', 0)}, last policy version {m.get('policy_version', 0)}, "
        f"episodes used {m.get('episodes_used', 0)}, dropped {dropped} "
        f"({sum(dropped.values()) / len(eps):.1%} of the arena's episodes), "
        f"mean policy lag {sum(x.get('policy_lag', 0) for x in mets) / max(len(mets), 1):.2f}"
    )
    print(
        f"  fallback actions {sum(e['fallbacks'] for e in eps)}, robots that hot-swapped to "
        f"the trainer's versions: {len(swapped)}/{len(names)}; logs {logs}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
