"""ivrl_report: tables, intervals, the ordering verdicts and the README block from a results CSV."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from ivrl_ros.learning import results_report as rr
from ivrl_ros.learning.results_tables import CURVE_FIELDS, RESULT_FIELDS, curves_path, write_tables

WINS = {  # scenario -> algorithm -> final win rate per seed
    "alpha": {
        "ivdac_mix": [0.9, 0.95, 1.0],
        "ivdac_sum": [0.4, 0.5, 0.45],
        "coma": [0.1, 0.0, 0.2],
    },
    "beta": {"ivdac_mix": [0.3, 0.5, 0.7], "ivdac_sum": [0.6, 0.4, 0.8], "coma": [0.5, 0.5, 0.5]},
}


def make_results(tmp: Path, name: str = "study.csv") -> Path:
    rows, curves = [], []
    for scen, algos in WINS.items():
        for algo, wins in algos.items():
            for seed, w in enumerate(wins):
                run = f"{algo}_{scen}_s{seed}"
                key = {
                    "run": run,
                    "algorithm": algo,
                    "variant": "default",
                    "scenario": scen,
                    "seed": seed,
                }
                rows.append(
                    {
                        **key,
                        "env_steps": 20000,
                        "final_win_rate": w,
                        "final_kills_per_unit": 2 * w,
                        "final_allies_lost": 1.0,
                        "final_ep_len": 30.0,
                        "eval_episodes": 200,
                        "last_eval_win_rate": w,
                        "best_win_rate": w,
                        "steps_to_80": 10000 if w >= 0.8 else "",
                        "policy_version": 10,
                        "wall_s": 5.0,
                    }
                )
                curves += [
                    {
                        **key,
                        "env_steps": s + seed,
                        "win_rate": w * s / 20000,
                        "kills_per_unit": 2 * w * s / 20000,
                    }
                    for s in (0, 10000, 20000)
                ]
    results = tmp / name
    write_tables(rows, curves, results)
    return results


@pytest.mark.slow
def test_report_tables_intervals_ordering_and_readme_block(tmp_path):
    results = make_results(tmp_path)
    readme = tmp_path / "README.md"
    readme.write_text(
        "intro\n<!-- ivrl_report:study:start -->\nold\n<!-- ivrl_report:study:end -->\nrest\n"
    )
    assert rr.main([str(results), "--img-dir", str(tmp_path / "img"), "--readme", str(readme)]) == 0
    md = (tmp_path / "study.md").read_text()
    # alpha: ivdac_mix mean 0.95, its CI inside the seeds' range; ordering holds with the CIs apart
    line = next(row for row in md.splitlines() if row.startswith("| ivdac_mix | 3 |"))
    point, lo, hi = [
        float(x)
        for x in line.split("|")[4].replace("[", "").replace("]", "").replace(",", "").split()
    ]
    assert point == pytest.approx(0.95, abs=0.005) and 0.9 <= lo <= point <= hi <= 1.0
    assert (
        "`alpha`: ivdac_mix 0.95 vs ivdac_sum 0.45: holds, intervals apart; "
        "ivdac_sum 0.45 vs coma 0.10: holds, intervals apart" in md
    )
    # beta: ivdac_mix 0.50 < ivdac_sum 0.60 with overlapping intervals
    assert "ivdac_mix 0.50 vs ivdac_sum 0.60: reversed in the mean, intervals overlap" in md
    assert "### All scenarios (2: alpha, beta), seeds [0, 1, 2]" in md
    for name in ("study_profiles.png", "study_alpha.png", "study_beta.png"):
        assert (tmp_path / "img" / name).stat().st_size > 5000
    text = readme.read_text()
    assert text.startswith("intro\n") and text.endswith("rest\n") and "\nold\n" not in text
    # the headline table: algorithms best first, one column per scenario
    assert "| algorithm | `alpha` | `beta` |" in text
    assert text.index("| ivdac_mix | 0.95 [") < text.index("| coma | ")


@pytest.mark.slow
def test_one_seed_gives_no_interval_verdict(tmp_path):
    results = make_results(tmp_path)
    with open(results) as f:
        rows = [r for r in csv.DictReader(f) if r["seed"] == "0"]
    _, stats = rr.final_table(rows)
    assert "1 seed: too few for an interval" in "\n".join(rr.ordering(stats))


def test_iqm_is_the_interquartile_mean():
    scores = np.array([[0.0], [0.1], [0.2], [0.3], [0.4], [0.5], [0.6], [10.0]])
    assert rr.iqm(scores) == pytest.approx(np.mean([0.2, 0.3, 0.4, 0.5]))  # the middle half


def test_no_aggregate_without_a_common_seed(tmp_path):
    results = make_results(tmp_path)
    with open(results) as f:
        rows = [r for r in csv.DictReader(f) if not (r["algorithm"] == "coma" and r["seed"] != "0")]
    rows = [r for r in rows if not (r["scenario"] == "beta" and r["seed"] == "0")]
    assert "no aggregate" in "\n".join(rr.aggregate(rows, None))
    assert RESULT_FIELDS and CURVE_FIELDS and curves_path(results).exists()


@pytest.mark.slow
def test_a_study_folder_report_names_its_files_after_the_folder(tmp_path):
    """results.csv in studies/<name>/: results.md beside it, the plots in img/, the README block
    named after the folder."""
    study = tmp_path / "demo_study"
    study.mkdir()
    results = make_results(study, "results.csv")
    assert curves_path(results) == study / "curves.csv" and (study / "curves.csv").exists()
    readme = tmp_path / "README.md"
    readme.write_text(
        "<!-- ivrl_report:demo_study:start -->\n<!-- ivrl_report:demo_study:end -->\n"
    )
    assert rr.main([str(results), "--readme", str(readme)]) == 0
    md = (study / "results.md").read_text()
    assert "![performance profiles](img/profiles.png)" in md and "](img/alpha.png)" in md
    assert all((study / "img" / f).exists() for f in ("profiles.png", "alpha.png", "beta.png"))
    assert "| ivdac_mix | 0.95 [" in readme.read_text()


def test_a_table_without_the_columns_is_one_clear_error(tmp_path, capsys):
    bad = tmp_path / "other.csv"
    bad.write_text("algo,seed,final_win_200\nivdac_mix,0,0.5\n")
    assert rr.main([str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"ivrl_report: error: {bad} lacks")
    assert "run, scenario, env_steps, final_win_rate" in err and "Traceback" not in err
    empty = tmp_path / "empty.csv"
    empty.write_text(",".join(RESULT_FIELDS) + "\n")
    assert rr.main([str(empty)]) == 2
    assert "has no rows" in capsys.readouterr().err
    assert rr.main([str(tmp_path / "none.csv")]) == 2
    assert "does not exist" in capsys.readouterr().err


def paired_row(line: str) -> list[str]:
    return [c.strip() for c in line.split("|")[1:-1]]


def test_paired_comparison_per_seed_interval_and_record(tmp_path, capsys):
    results = make_results(tmp_path)
    assert rr.main([str(results), "--paired", "ivdac_mix", "ivdac_sum"]) == 0
    out = capsys.readouterr().out
    rows = {
        r[0]: r for r in map(paired_row, out.splitlines()) if r and r[0] in (*WINS, "all scenarios")
    }
    # alpha: differences 0.5 / 0.45 / 0.55, all wins; beta: -0.3 / +0.1 / -0.1
    alpha, beta, pooled = rows["alpha"], rows["beta"], rows["all scenarios"]
    assert alpha[1:4] == ["3", "0.950", "0.450"] and alpha[5] == "3 / 0 / 0"
    diff, lo, hi = (
        float(x) for x in alpha[4].replace("[", "").replace("]", "").replace(",", "").split()
    )
    assert diff == pytest.approx(0.5) and 0.45 <= lo <= diff <= hi <= 0.55
    assert alpha[6] == "s0 +0.500, s1 +0.450, s2 +0.550"
    assert beta[5] == "1 / 2 / 0" and beta[4].startswith("-0.100 [")
    assert pooled[1] == "6" and pooled[5] == "4 / 2 / 0" and pooled[4].startswith("+0.200 [")

    # a later table's row replaces the earlier one's: ivdac_sum's alpha seed 0 redrawn at 0.9
    later = tmp_path / "later.csv"
    with open(results) as f:
        redraw = [r for r in csv.DictReader(f) if r["run"] == "ivdac_sum_alpha_s0"]
    redraw[0]["final_win_rate"] = "0.9"
    write_tables(redraw, [], later)
    assert rr.main([str(results), str(later), "--paired", "ivdac_mix", "ivdac_sum"]) == 0
    alpha = next(
        r for r in map(paired_row, capsys.readouterr().out.splitlines()) if r and r[0] == "alpha"
    )
    assert alpha[6].startswith("s0 +0.000,") and alpha[5] == "2 / 0 / 1"


def test_paired_on_the_learning_curves_and_bad_pairs(tmp_path, capsys):
    results = make_results(tmp_path)
    assert rr.main([str(results), "--paired", "ivdac_mix", "coma", "--metric", "mean_win"]) == 0
    alpha = next(
        r for r in map(paired_row, capsys.readouterr().out.splitlines()) if r and r[0] == "alpha"
    )
    # a curve's points are 0, w/2, w: its mean is w/2
    assert alpha[2:4] == [f"{0.95 / 2:.3f}", f"{0.1 / 2:.3f}"]
    assert rr.main([str(results), "--paired", "ivdac_mix", "qmix"]) == 2
    err = capsys.readouterr().err
    assert "ivdac_mix and qmix share no scenario and seed" in err and "coma" in err
    assert rr.main([str(results), "--paired", "ivdac_mix", "coma", "--metric", "win"]) == 2
    assert "has no column 'win'" in capsys.readouterr().err
