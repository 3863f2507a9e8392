"""Soak benchmark (not in CI): a whole team learning for a long time, watched from outside.

    PYTHONPATH=. python bench/soak.py [--minutes 30] [--every 30] [--run-dir runs/soak]

Runs ``team`` (arena_node + one agent_node per robot + central_trainer, lockstep) for
``--minutes``, samples the resident set size of every node process every ``--every`` seconds
(from ``/proc``, pids from the team's ``pids.json``), and at the end reports per node: RSS at the
first sample after warm-up, at the end, and the growth; ERROR / WARN line counts of each node's
log and the most frequent error texts; the arena's episode count, fallbacks and resends; the
trainer's updates and dropped episodes by reason (``metrics.jsonl``). Issue 9 asks for memory
growth <= 5% and no unexplained drops. Writes ``soak.json`` (all samples) to the run dir.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def log_counts(path: Path) -> tuple[int, int, Counter]:
    """(errors, warnings, most common error texts with numbers masked) of one node log."""
    errors, warns, texts = 0, 0, Counter()
    if not path.exists():
        return 0, 0, texts
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith("[ERROR]"):
            errors += 1
            texts[re.sub(r"\d+(\.\d+)?", "#", line.split("]: ", 1)[-1])[:110]] += 1
        elif line.startswith("[WARN]"):
            warns += 1
    return errors, warns, texts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--every", type=float, default=30.0, help="seconds between RSS samples")
    ap.add_argument(
        "--warmup",
        type=float,
        default=60.0,
        help="seconds before the baseline RSS sample (imports, first updates)",
    )
    ap.add_argument("--run-dir", default="runs/soak")
    ap.add_argument("--batch-episodes", type=int, default=8)
    a = ap.parse_args(argv)
    run = Path(a.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [
        sys.executable,
        "-m",
        "ivrl_ros.nodes.team",
        "--duration",
        str(a.minutes * 60),
        "--run-dir",
        str(run),
        "--no-gif",
        "--no-plot",
        "--batch-episodes",
        str(a.batch_episodes),
        "--progress-every",
        "60",
    ]
    t0 = time.monotonic()
    team = subprocess.Popen(
        cmd,
        env=env,
        cwd=str(REPO),
        stdout=open(run / "team.out", "w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    samples: list[dict] = []
    while team.poll() is None:
        time.sleep(min(a.every, 5.0) if not samples else a.every)
        try:
            pids = json.loads((run / "pids.json").read_text())
        except (OSError, ValueError):
            continue
        s = {"t": round(time.monotonic() - t0, 1)}
        s.update({name: rss_mb(pid) for name, pid in pids.items()})
        samples.append(s)
        print(
            f"[soak] t={s['t']:.0f}s "
            + " ".join(f"{k}={v:.0f}MB" for k, v in s.items() if k != "t" and v is not None),
            flush=True,
        )
    (run / "soak.json").write_text(json.dumps(samples))

    names = sorted({k for s in samples for k in s if k != "t"})
    base = next((s for s in samples if s["t"] >= a.warmup), samples[0] if samples else {})
    last = next((s for s in reversed(samples) if any(v for k, v in s.items() if k != "t")), {})
    print(f"\nsoak: {a.minutes:g} min team run, RSS from t={base.get('t')}s to t={last.get('t')}s")
    print("| node | RSS start (MB) | RSS end (MB) | growth | errors | warnings |")
    print("| --- | --- | --- | --- | --- | --- |")
    all_texts = Counter()
    for n in names:
        b, e = base.get(n), last.get(n)
        err, warn, texts = log_counts(run / "logs" / f"{n}.log")
        all_texts.update(texts)
        grow = f"{100 * (e - b) / b:+.1f}%" if b and e else "n/a"
        print(f"| {n} | {b or 0:.0f} | {e or 0:.0f} | {grow} | {err} | {warn} |")
    metrics = (
        [
            json.loads(line)
            for line in (run / "metrics.jsonl").read_text().splitlines()
            if line.strip()
        ]
        if (run / "metrics.jsonl").exists()
        else []
    )
    m = metrics[-1] if metrics else {}
    episodes = (
        max(0, len((run / "episodes.csv").read_text().splitlines()) - 1)
        if (run / "episodes.csv").exists()
        else 0
    )
    print(
        f"\narena episodes: {episodes}; trainer updates: {m.get('updates')}, episodes used: "
        f"{m.get('episodes_used')}, dropped: {m.get('dropped')}, bad input: {m.get('bad_input')}"
    )
    for text, k in all_texts.most_common(6):
        print(f"  {k:6d} x {text}")
    return team.returncode or 0


if __name__ == "__main__":
    raise SystemExit(main())
