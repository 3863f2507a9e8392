"""The report of a sweep, regenerated from its results tables alone (``ivrl_sweep`` writes them).

    ivrl_report studies/baselines/results.csv [--md results.md] [--img-dir img] [--readme README.md]
    ivrl_report RESULTS.csv [MORE.csv ...] --paired A B [--metric final_win_rate|mean_win|COLUMN]

Per scenario: greedy win rate and enemies killed per unit against env steps (mean over seeds,
95% bootstrap confidence band), and a final-performance table (mean and IQM of the re-evaluated
final win rate with 95% stratified-bootstrap intervals, kills per unit); over all scenarios the
IQM and performance profiles of ``rliable`` (Agarwal et al. 2021), on the seeds every
algorithm has on every scenario. The paper's ordering (IVDAC-mix > IVDAC-sum > COMA, VDN, IA2C)
is checked scenario by scenario, saying where the intervals separate. ``--readme`` rewrites the
block between ``<!-- ivrl_report:NAME:start -->`` and ``<!-- ivrl_report:NAME:end -->`` (NAME:
the study folder of a ``results.csv``, else the CSV's stem). ``--paired A B`` prints the paired
comparison of two algorithms instead (``paired``): per seed, per scenario and pooled.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import warnings
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .paired import compare, paired_lines, values
from .results_tables import TableError, curves_path, read_rows

REPS = 5000
"""bootstrap resamples of every interval"""
PAPER_ORDER = ("ivdac_mix", "ivdac_sum", ("coma", "vdn", "ia2c"))
"""the paper's claim: IVDAC-mix > IVDAC-sum > each of COMA, VDN, IAL (IA2C here)"""


REPORT_COLUMNS = (
    "run",
    "algorithm",
    "scenario",
    "seed",
    "env_steps",
    "final_win_rate",
    "final_kills_per_unit",
    "best_win_rate",
    "steps_to_80",
)
"""the results-table columns the report reads"""
MEAN_WIN = "mean_win"
"""the metric of the area under a run's learning curve: its mean greedy evaluation win rate"""


def report_name(results: Path) -> str:
    """A report's name (its README markers): the study folder of a ``results.csv``, else the
    CSV's stem."""
    return results.parent.name if results.stem == "results" else results.stem


def with_mean_win(rows: list[dict], curves: list[dict]) -> list[dict]:
    """The rows with ``mean_win``: the mean of the run's curve win rates (every periodic greedy
    evaluation: learning per env step in one number); rows without a curve get none."""
    per_run = defaultdict(list)
    for c in curves:
        per_run[c["run"]].append(float(c["win_rate"]))
    return [
        dict(r, **{MEAN_WIN: np.mean(per_run[r["run"]])} if per_run.get(r["run"]) else {})
        for r in rows
    ]


def interval(scores: np.ndarray, func, seed: int = 0) -> tuple[float, float, float]:
    """(point, low, high): ``func`` of runs x tasks ``scores`` with rliable's 95% stratified
    bootstrap interval (runs resampled within each task)."""
    from rliable import library as rly

    with warnings.catch_warnings():  # arch deprecates RandomState seeding; rliable still uses it
        warnings.simplefilter("ignore", FutureWarning)
        point, ci = rly.get_interval_estimates(
            {"x": scores},
            lambda s: np.array([func(s)]),
            reps=REPS,
            random_state=np.random.RandomState(seed),
        )
    return float(point["x"][0]), float(ci["x"][0, 0]), float(ci["x"][1, 0])


def iqm(scores: np.ndarray) -> float:
    from rliable import metrics

    return float(metrics.aggregate_iqm(scores))


def mean(scores: np.ndarray) -> float:
    return float(np.mean(scores))


def fmt(ci: tuple[float, float, float], digits: int = 2) -> str:
    p, lo, hi = ci
    return f"{p:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def by(rows: Sequence[dict], *keys: str) -> dict[tuple, list[dict]]:
    out: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        out[tuple(r[k] for k in keys)].append(r)
    return out


def label(row_or_algo) -> str:
    """algorithm, plus its variant unless 'default'."""
    if isinstance(row_or_algo, str):
        return row_or_algo
    v = row_or_algo.get("variant", "default")
    return row_or_algo["algorithm"] + ("" if v == "default" else f"[{v}]")


def final_table(rows: list[dict]) -> tuple[list[str], dict[str, dict]]:
    """Per scenario, algorithm -> stats of the final re-evaluated policies; markdown lines."""
    lines, stats = [], {}
    for (scen,), rs in sorted(by(rows, "scenario").items()):
        lines += [
            f"\n### `{scen}`\n",
            "| algorithm | seeds | env steps | final win rate: mean [95% CI] | IQM [95% CI] | "
            "kills / unit: mean [95% CI] | best eval win (mean) | first eval >= 0.8 (median) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        groups = defaultdict(list)
        for r in rs:
            groups[label(r)].append(r)
        stats[scen] = {}
        for algo, g in sorted(
            groups.items(), key=lambda kv: -np.mean([float(r["final_win_rate"]) for r in kv[1]])
        ):
            win = np.array([[float(r["final_win_rate"])] for r in g])
            kills = np.array([[float(r["final_kills_per_unit"])] for r in g])
            w, q, k = interval(win, mean), interval(win, iqm), interval(kills, mean)
            hit = [int(r["steps_to_80"]) for r in g if r["steps_to_80"] not in ("", None)]
            first = (
                f"{int(np.median(hit)) // 1000}k ({len(hit)}/{len(g)})"
                if hit
                else f"never (0/{len(g)})"
            )
            steps = sorted({int(r["env_steps"]) // 1000 for r in g})
            lines.append(
                f"| {algo} | {len(g)} | {'/'.join(f'{s}k' for s in steps)} | {fmt(w)} | "
                f"{fmt(q)} | {fmt(k)} | {np.mean([float(r['best_win_rate']) for r in g]):.2f} | {first} |"
            )
            stats[scen][algo] = {"win": w, "kills": k, "n": len(g)}
    return lines, stats


def ordering(stats: dict[str, dict]) -> list[str]:
    """Does IVDAC-mix > IVDAC-sum > {COMA, VDN, IA2C} hold, scenario by scenario?"""
    lines = []
    for scen, s in sorted(stats.items()):
        mix, summ, rest = PAPER_ORDER
        if mix not in s or summ not in s:
            continue
        parts = []
        pairs = [(mix, summ)] + [(summ, b) for b in rest if b in s]
        for a, b in pairs:
            (pa, la, ha), (pb, lb, hb) = s[a]["win"], s[b]["win"]
            n = min(s[a]["n"], s[b]["n"])
            if n < 3:  # a bootstrap over one or two seeds is no interval
                verdict = (
                    "holds" if pa > pb else "reversed"
                ) + f" in the mean ({n} seed{'s' if n > 1 else ''}: too few for an interval)"
            elif pa > pb:
                verdict = (
                    "holds, intervals apart" if la > hb else "holds in the mean, intervals overlap"
                )
            else:
                verdict = (
                    "reversed, intervals apart"
                    if lb > ha
                    else "reversed in the mean, intervals overlap"
                )
            parts.append(f"{a} {pa:.2f} vs {b} {pb:.2f}: {verdict}")
        lines.append(f"- `{scen}`: " + "; ".join(parts))
    return lines


def aggregate(rows: list[dict], img: Path | None) -> list[str]:
    """IQM over all scenarios (seeds common to every algorithm x scenario) + performance profiles."""
    from rliable import library as rly

    scenarios = sorted({r["scenario"] for r in rows})
    algos = sorted({label(r) for r in rows})
    cell = {(label(r), r["scenario"], int(r["seed"])): float(r["final_win_rate"]) for r in rows}
    seeds = sorted({int(r["seed"]) for r in rows})
    common = [k for k in seeds if all((a, s, k) in cell for a in algos for s in scenarios)]
    if not common:
        return ["\nNo seed has finished every algorithm on every scenario yet: no aggregate."]
    scores = {a: np.array([[cell[(a, s, k)] for s in scenarios] for k in common]) for a in algos}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        point, ci = rly.get_interval_estimates(
            scores,
            lambda x: np.array([iqm(x), mean(x)]),
            reps=REPS,
            random_state=np.random.RandomState(0),
        )
    lines = [
        f"\n### All scenarios ({len(scenarios)}: {', '.join(scenarios)}), seeds {common}\n",
        "| algorithm | IQM of final win rate [95% CI] | mean [95% CI] |",
        "|---|---|---|",
    ]
    for a in sorted(algos, key=lambda a: -point[a][0]):
        lines.append(
            f"| {a} | {fmt((point[a][0], ci[a][0, 0], ci[a][1, 0]))} | "
            f"{fmt((point[a][1], ci[a][0, 1], ci[a][1, 1]))} |"
        )
    if img is not None:
        taus = np.linspace(0.0, 1.0, 41)
        prof, prof_ci = rly.create_performance_profile(scores, taus, reps=2000)
        plt = _plt()
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for a in sorted(algos):
            (line,) = ax.plot(taus, prof[a], label=a)
            ax.fill_between(taus, prof_ci[a][0], prof_ci[a][1], color=line.get_color(), alpha=0.15)
        ax.set_xlabel("final win rate tau")
        ax.set_ylabel("fraction of runs with win rate > tau")
        ax.set_title(f"performance profiles over {len(scenarios)} scenarios x {len(common)} seeds")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(img, dpi=110)
        plt.close(fig)
        lines.append(f"\n![performance profiles]({img.name})")
    return lines


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_curves(curves: list[dict], scenario: str, out: Path) -> Path:
    """Win rate and kills per unit against env steps: mean over seeds, 95% bootstrap band. The
    k-th evaluation of every run is one point, at the median env steps of those evaluations."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    rng = np.random.default_rng(0)
    for (algo,), rs in sorted(
        by([c for c in curves if c["scenario"] == scenario], "algorithm").items()
    ):
        runs = by(rs, "run")
        length = min(len(v) for v in runs.values())
        for ax, key in zip(axes, ("win_rate", "kills_per_unit")):
            y = np.array(
                [
                    [float(r[key]) for r in sorted(v, key=lambda r: int(r["env_steps"]))[:length]]
                    for v in runs.values()
                ]
            )  # [runs, k]
            x = np.median(
                [
                    [
                        int(r["env_steps"])
                        for r in sorted(v, key=lambda r: int(r["env_steps"]))[:length]
                    ]
                    for v in runs.values()
                ],
                0,
            )
            boot = y[rng.integers(0, len(y), (1000, len(y)))].mean(1)  # [1000, k]
            (line,) = ax.plot(x, y.mean(0), label=f"{algo} (n={len(y)})")
            ax.fill_between(
                x, *np.percentile(boot, [2.5, 97.5], 0), color=line.get_color(), alpha=0.12
            )
    for ax, name in zip(axes, ("greedy win rate", "enemies killed per unit")):
        ax.set_xlabel("env steps")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{scenario}: mean over seeds, 95% bootstrap band")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def report(results: Path, md: Path, img_dir: Path, title: str = "") -> str:
    """Write the markdown report (and its plots); returns the README block."""
    rows = read_rows(results, REPORT_COLUMNS)
    if not rows:
        raise TableError(f"{results} has no rows")
    curves = read_rows(curves_path(results)) if curves_path(results).exists() else []
    name = report_name(results)
    prefix = "" if results.stem == "results" else f"{results.stem}_"
    img_dir.mkdir(parents=True, exist_ok=True)
    rel = lambda p: Path(os.path.relpath(p, md.parent)).as_posix()
    table, stats = final_table(rows)
    body = [
        f"# {title or name}\n",
        f"Regenerated by `ivrl_report {results.as_posix()}` from `{results.name}` and "
        f"`{curves_path(results).name}` ({len(rows)} runs). Final win rate: the final policy "
        "re-evaluated greedily on held-out episodes (`eval_episodes` column); intervals: 95% "
        f"stratified bootstrap over seeds ({REPS} resamples, rliable); IQM: interquartile mean.\n",
        "## The paper's ordering (IVDAC-mix > IVDAC-sum > COMA, VDN, IAL)\n",
        *ordering(stats),
        "\n## Final performance",
        *table,
    ]
    agg_img = img_dir / f"{prefix}profiles.png"
    body += aggregate(rows, agg_img)
    body = [line.replace(f"]({agg_img.name})", f"]({rel(agg_img)})") for line in body]
    body.append("\n## Learning curves\n")
    for scen in sorted({r["scenario"] for r in curves}):
        p = plot_curves(curves, scen, img_dir / f"{prefix}{scen}.png")
        body.append(f"![{scen}]({rel(p)})\n")
    md.parent.mkdir(parents=True, exist_ok=True)
    md.write_text("\n".join(body) + "\n")
    cells = [len(g) for g in by(rows, "scenario", "algorithm").values()]
    seeds = f"{min(cells)}" if min(cells) == max(cells) else f"{min(cells)}-{max(cells)}"
    lo, hi = (f(int(r["env_steps"]) // 1000 for r in rows) for f in (min, max))
    budgets = f"{lo}k" if lo == hi else f"{lo}-{hi}k"
    return "\n".join(
        [
            f"{len(rows)} runs, {seeds} seeds per algorithm and scenario, {budgets} env steps "
            "each; final win rate (the final policy re-evaluated greedily), mean over seeds "
            f"[95% bootstrap CI]; full report: [{md.as_posix()}]({md.as_posix()}).",
            "",
            *headline_table(stats),
        ]
    )


def headline_table(stats: dict[str, dict]) -> list[str]:
    """Algorithm rows x scenario columns of the mean final win rate [95% CI], best first."""
    scens = sorted(stats)
    algos = {a for s in stats.values() for a in s}
    order = sorted(
        algos, key=lambda a: -np.mean([stats[s][a]["win"][0] for s in scens if a in stats[s]])
    )
    lines = [
        "| algorithm | " + " | ".join(f"`{s}`" for s in scens) + " |",
        "|---|" + "---|" * len(scens),
    ]
    for a in order:
        cells = [fmt(stats[s][a]["win"]) if a in stats[s] else "" for s in scens]
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    return lines


def replace_block(path: Path, name: str, block: str) -> bool:
    """Rewrite the text between the ivrl_report markers of ``name`` in ``path``."""
    text = path.read_text()
    start, end = f"<!-- ivrl_report:{name}:start -->", f"<!-- ivrl_report:{name}:end -->"
    pat = re.compile(re.escape(start) + ".*?" + re.escape(end), re.S)
    if not pat.search(text):
        return False
    path.write_text(pat.sub(lambda m: f"{start}\n{block}\n{end}", text))
    return True


def paired_report(paths: list[Path], pairs: list[list[str]], metric: str) -> list[str]:
    """The paired comparisons of ``pairs`` over the rows of ``paths`` (a later table's row of
    the same algorithm, scenario and seed replaces an earlier one)."""
    rows: list[dict] = []
    for path in paths:
        need = ("algorithm", "scenario", "seed") + (("run",) if metric == MEAN_WIN else ())
        table = read_rows(path, need)
        if metric == MEAN_WIN:
            table = with_mean_win(table, read_rows(curves_path(path), ("run", "win_rate")))
        elif table and metric not in table[0]:
            raise TableError(f"{path} has no column {metric!r} (see --metric)")
        rows += table
    cells, lines = values(rows, metric), []
    for a, b in pairs:
        found = compare(cells, a, b, metric)
        if not found:
            have = sorted({k[0] for k in cells})
            raise TableError(f"{a} and {b} share no scenario and seed; the tables have: {have}")
        lines += paired_lines(found)
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="ivrl_report",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "results",
        nargs="+",
        help="results CSV of ivrl_sweep (its curves beside it); "
        "several only with --paired (a later one's rows replace an earlier one's)",
    )
    p.add_argument("--md", default=None, help="markdown report (default: beside the CSV, .md)")
    p.add_argument(
        "--img-dir", default=None, help="where the plots go (default: img/ beside the CSV)"
    )
    p.add_argument("--readme", default=None, help="also rewrite this file's ivrl_report block")
    p.add_argument("--title", default="")
    p.add_argument(
        "--paired",
        nargs=2,
        action="append",
        metavar=("A", "B"),
        default=[],
        help="print the per-seed comparison A - B (mean, 95%% bootstrap interval, wins / losses) "
        "instead of the report; repeatable",
    )
    p.add_argument(
        "--metric",
        default="final_win_rate",
        help="the paired comparison's column (default final_win_rate; mean_win: the mean of the "
        "run's periodic evaluations, from the curves table)",
    )
    a = p.parse_args(argv)
    paths = [Path(r) for r in a.results]
    try:
        if a.paired:
            print("\n".join(paired_report(paths, a.paired, a.metric)).strip())
            return 0
        if len(paths) > 1:
            p.error("one results CSV makes a report (several only with --paired)")
        results = paths[0]
        md = Path(a.md) if a.md else results.with_suffix(".md")
        img = Path(a.img_dir) if a.img_dir else results.parent / "img"
        block = report(results, md, img, a.title)
    except TableError as e:
        print(f"ivrl_report: error: {e}", file=sys.stderr)
        return 2
    name = report_name(results)
    if a.readme and not replace_block(Path(a.readme), name, block):
        print(f"ivrl_report: error: {a.readme} has no ivrl_report:{name} markers", file=sys.stderr)
        return 2
    print(f"wrote {md}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
