"""Results of many runs: a markdown/CSV table (algo x scenario x seed) and combined plots.

python -m ivrl_ros.learning.report RUN_DIR... --csv docs/results/x.csv --md docs/results/x.md
    --plot docs/img/x.png [--title ...]
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
from collections import defaultdict
from pathlib import Path

from .metrics import plot_compare, read_csv


def run_row(run_dir: Path) -> dict | None:
    s = run_dir / "summary.json"
    cfgp = run_dir / "config.yaml"
    ev = read_csv(run_dir / "eval.csv")
    if not ev:
        return None
    import yaml

    cfg = yaml.safe_load(open(cfgp)) if cfgp.exists() else {}
    summ = json.load(open(s)) if s.exists() else {}
    last = ev[-1]
    best = max(float(r["win_rate"]) for r in ev)
    fe = (
        json.load(open(run_dir / "final_eval.json"))
        if (run_dir / "final_eval.json").exists()
        else {}
    )
    first80 = next((int(float(r["env_steps"])) for r in ev if float(r["win_rate"]) >= 0.8), None)
    return {
        "algo": cfg.get("algo", {}).get("name", "?"),
        "scenario": cfg.get("scenario", "?"),
        "seed": cfg.get("seed", "?"),
        "env_steps": int(float(last["env_steps"])),
        "final_win_rate": float(last["win_rate"]),
        "best_win_rate": best,
        "steps_to_80": first80 if first80 is not None else "",
        "final_win_200": fe.get("win_rate", ""),
        "final_win_200_episodes": fe.get("episodes", ""),
        "final_kills_per_unit": float(last["kills_per_unit"]),
        # behaviour of the re-evaluated greedy policy (blank for re-evaluations older than these keys)
        "final_200_kills_per_unit": fe.get("kills_per_unit", ""),
        "final_200_allies_lost": fe.get("allies_lost", ""),
        "final_200_ep_len": fe.get("ep_len", ""),
        "final_ext_return": float(last["ext_return"]),
        "wall_s": float(summ.get("wall_s", last.get("wall_s", 0.0))),
        "finished": bool(summ),
        "run_dir": str(run_dir),
    }


def _num(x, digits: int) -> str:
    return "-" if x == "" else f"{float(x):.{digits}f}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+")
    p.add_argument("--csv")
    p.add_argument("--md")
    p.add_argument("--plot")
    p.add_argument("--title", default="")
    p.add_argument(
        "--key",
        action="append",
        default=None,
        help="eval.csv column(s) to plot (default win_rate); the 2nd, 3rd.. go to <plot>_<key>.png",
    )
    p.add_argument("--command", default="", help="command line recorded in the markdown")
    a = p.parse_args(argv)
    rows = [r for r in (run_row(Path(d)) for d in a.runs) if r]
    rows.sort(key=lambda r: (r["scenario"], r["algo"], str(r["seed"])))
    if a.csv:
        Path(a.csv).parent.mkdir(parents=True, exist_ok=True)
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    groups = defaultdict(list)
    for r in rows:
        groups[(r["scenario"], r["algo"])].append(r)
    if a.md:
        Path(a.md).parent.mkdir(parents=True, exist_ok=True)
        with open(a.md, "w") as f:
            f.write(f"# {a.title or 'Training results'}\n\n")
            if a.command:
                f.write(f"Command: `{a.command}`\n\n")
            f.write("Greedy evaluation (32 episodes per evaluation point) on the fast path.\n\n")
            f.write(
                "| scenario | algo | seed | env steps | final win (32 ep) | final win (re-eval) | best win | "
                "first eval >= 0.8 at | kills/unit | allies lost (re-eval) | ep len (re-eval) | "
                "ext return | wall s |\n"
                "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
            )
            for r in rows:
                fw = (
                    f"{r['final_win_200']:.3f} ({r['final_win_200_episodes']} ep)"
                    if r["final_win_200"] != ""
                    else "-"
                )
                f.write(
                    f"| {r['scenario']} | {r['algo']} | {r['seed']} | {r['env_steps']} | "
                    f"{r['final_win_rate']:.3f} | {fw} | {r['best_win_rate']:.3f} | {r['steps_to_80'] or '-'} | "
                    f"{r['final_kills_per_unit']:.2f} | {_num(r['final_200_allies_lost'], 2)} | "
                    f"{_num(r['final_200_ep_len'], 1)} | {r['final_ext_return']:.1f} | {r['wall_s']:.0f} |\n"
                )
            f.write(
                "\n| scenario | algo | seeds | median final win (32 ep) | median final win (re-eval) | "
                "median best win |\n|---|---|---|---|---|---|\n"
            )
            for (scen, algo), rs in sorted(groups.items()):
                re = [r["final_win_200"] for r in rs if r["final_win_200"] != ""]
                f.write(
                    f"| {scen} | {algo} | {len(rs)} | "
                    f"{statistics.median(r['final_win_rate'] for r in rs):.3f} | "
                    f"{statistics.median(re) if re else float('nan'):.3f} | "
                    f"{statistics.median(r['best_win_rate'] for r in rs):.3f} |\n"
                )
    if a.plot:
        by_algo = defaultdict(list)
        for r in rows:
            by_algo[r["algo"]].append(r["run_dir"])
        keys = a.key or ["win_rate"]
        plot_compare(by_algo, a.plot, a.title, keys[0])
        for k in keys[1:]:
            pp = Path(a.plot)
            plot_compare(by_algo, pp.with_name(f"{pp.stem}_{k}{pp.suffix}"), f"{a.title} ({k})", k)
    for r in rows:
        print(
            f"{r['scenario']:24s} {r['algo']:14s} s{r['seed']} steps {r['env_steps']:7d} "
            f"final {r['final_win_rate']:.3f} best {r['best_win_rate']:.3f} wall {r['wall_s']:.0f}s"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
