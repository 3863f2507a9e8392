"""Every learning CLI answers bad input with one line and a hint (exit 2), never a traceback:
ivrl_train, ivrl_eval, ivrl_export, ivrl_sweep, ivrl_record, ivrl_replay (the installed commands),
the checkpoint loader that all of them share, and agent_node given the wrong policy file."""

from __future__ import annotations

import re
import subprocess
import sys
import time

import pytest
from cli_helpers import assert_one_line_error, exe, run

from ivrl_ros.learning import checkpoint as ckpt
from ivrl_ros.learning.config import TrainConfig, build_train_config
from ivrl_ros.learning.deploy.onnx_export import export_checkpoint
from ivrl_ros.learning.training_state import TrainingState
from ivrl_ros.nodes.procs import ros_env, unique_domain_id
from sim.config import ConfigError, did_you_mean

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A real checkpoint, its ONNX export, and files that are not checkpoints."""
    d = tmp_path_factory.mktemp("files")
    state = TrainingState.fresh("homogeneous_long_range", "vdac_mix", 0)
    good = state.save(d / "checkpoint.pt")
    export_checkpoint(good, d / "policy.onnx")
    (d / "policy.bin").write_bytes((d / "policy.onnx").read_bytes())  # ONNX under another name
    (d / "garbage.pt").write_text("not a checkpoint\n")
    (d / "empty.pt").write_bytes(b"")
    data = good.read_bytes()
    (d / "cut.pt").write_bytes(data[: len(data) // 2])
    return d


# ------------------------------------------------------------------------- the checkpoint loader
@pytest.mark.parametrize(
    "name, error, hint",
    [
        ("missing.pt", ckpt.CheckpointMissingError, "no such checkpoint"),
        ("policy.onnx", ckpt.OnnxFileError, "onnx backend"),
        ("policy.bin", ckpt.OnnxFileError, "onnx backend"),
        ("garbage.pt", ckpt.NotACheckpointError, "not a torch file"),
        ("empty.pt", ckpt.NotACheckpointError, "empty file"),
        ("cut.pt", ckpt.NotACheckpointError, "damaged"),
    ],
)
def test_checkpoint_loader_names_what_the_file_is(files, name, error, hint):
    with pytest.raises(error) as e:
        ckpt.load_checkpoint(files / name)
    assert hint in str(e.value) and "\n" not in str(e.value)
    assert isinstance(e.value, ckpt.CheckpointError)


def test_checkpoint_loader_reads_a_run_folders_checkpoint(files, tmp_path):
    assert ckpt.load_checkpoint(files)["kind"] == ckpt.CHECKPOINT_KIND
    with pytest.raises(ckpt.CheckpointMissingError, match="no checkpoint.pt in this folder"):
        ckpt.load_checkpoint(tmp_path)


@pytest.mark.parametrize("name", ["missing.pt", "garbage.pt", "policy.onnx", "cut.pt"])
def test_ivrl_eval_bad_paths_are_one_line(files, name, tmp_path):
    hint = {"policy.onnx": "onnx backend", "missing.pt": "no such checkpoint"}.get(name, "")
    assert_one_line_error(run("ivrl_eval", str(files / name), cwd=tmp_path), hint)


@pytest.mark.slow
def test_python_m_evaluate_and_ivrl_export_refuse_onnx_in_one_line(files, tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "ivrl_ros.learning.evaluate", str(files / "policy.onnx")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert_one_line_error(p, "onnx backend")
    out = run("ivrl_export", str(files / "policy.onnx"), "-o", "x.onnx", cwd=tmp_path)
    assert_one_line_error(out, "ONNX model, not a torch checkpoint")


def test_ivrl_eval_is_installed_with_defaults_in_its_help(tmp_path):
    out = run("ivrl_eval", "--help", cwd=tmp_path)
    assert out.returncode == 0 and "(default: 200)" in out.stdout and "--write" in out.stdout


# ------------------------------------------------------------------------- config and --set
@pytest.mark.slow
@pytest.mark.parametrize(
    "override, hint",
    [
        ("total_env_steps=-5", "total_env_steps: must be >= 1"),
        ("lr=abc", "did you mean 'algo.lr'"),
        ("vec_mode=inprc", "did you mean 'inproc'"),
        ("algo.lr=[1", "not valid YAML"),
    ],
)
def test_ivrl_train_bad_set_is_one_line_with_a_hint(tmp_path, override, hint):
    assert_one_line_error(run("ivrl_train", "--set", override, cwd=tmp_path), hint)
    assert not (tmp_path / "runs").exists()  # nothing started


@pytest.mark.parametrize(
    "args, hint",
    [
        (["--scenario", "heterogenous_melee"], "did you mean 'heterogeneous_melee'"),
        (["--algo", "no_such_algo"], "unknown algorithm"),
    ],
)
def test_ivrl_train_bad_names_are_one_line(tmp_path, args, hint):
    assert_one_line_error(run("ivrl_train", *args, cwd=tmp_path), hint)


@pytest.mark.parametrize(
    "field", ["total_env_steps", "eval_every", "eval_episodes", "batch_episodes", "log_every"]
)
@pytest.mark.parametrize("value", [0, -1])
def test_train_config_ranges(field, value):
    with pytest.raises(ConfigError, match=f"{field}: must be >= 1"):
        TrainConfig(**{field: value})


def test_train_config_optional_limits():
    for over, msg in (
        ({"max_wall_minutes": 0}, "max_wall_minutes"),
        ({"stop_win_rate": 1.5}, "stop_win_rate"),
        ({"checkpoint_every": 0}, "checkpoint_every"),
        ({"n_workers": 0}, "n_workers"),
    ):
        with pytest.raises(ConfigError, match=msg):
            TrainConfig(**over)


@pytest.mark.parametrize(
    "override, hint",
    [
        ("lr=1", "'algo.lr'"),
        ("hidden=8", "'algo.model.hidden'"),
        ("algo.lrr=1", "'algo.lr'"),
        ("algo.model.hiden=8", "'algo.model.hidden'"),
        ("total_env_step=10", "'total_env_steps'"),
        ("algo.needs=learnd", "'learned'"),
    ],
)
def test_config_typos_get_a_did_you_mean(override, hint):
    with pytest.raises(ConfigError) as e:
        build_train_config(None, overrides=[override])
    assert f"did you mean {hint}?" in str(e.value)


def test_did_you_mean_is_silent_when_nothing_is_close():
    assert did_you_mean("xyzzy", ["seed", "scenario"]) == ""
    assert did_you_mean("sede", ["seed", "scenario"]) == " (did you mean 'seed'?)"


# ------------------------------------------------------------------------- sweep, record, replay
def test_ivrl_sweep_bad_files_are_one_line(tmp_path):
    (tmp_path / "broken.yaml").write_text("name: [x\n")
    assert_one_line_error(run("ivrl_sweep", "broken.yaml", cwd=tmp_path), "not valid YAML")
    (tmp_path / "typo.yaml").write_text("name: x\nalgoritms: [vdac_mix]\n")
    assert_one_line_error(run("ivrl_sweep", "typo.yaml", cwd=tmp_path), "did you mean 'algorithms'")


def test_ivrl_record_and_replay_errors_are_one_line_before_ros(files, tmp_path):
    cases = [
        (
            ["ivrl_record", "-o", "bag", "--scenario", "heterogenous_melee"],
            "did you mean 'heterogeneous_melee'",
        ),
        (["ivrl_record", "-o", "bag", "--topics", "("], "bad topic regular expression"),
        (["ivrl_record", "-o", str(files / "policy.onnx")], "a file; the bag is a folder"),
        (["ivrl_replay", "no_such_bag"], "no such bag folder"),
        (["ivrl_replay", str(files / "policy.onnx")], "not an MCAP bag"),
        (["ivrl_replay", "--rate", "-1", "x"], "--rate must be >= 0"),
    ]
    (tmp_path / "junk.mcap").write_text("junk")
    cases.append((["ivrl_replay", "junk.mcap"], "not a readable MCAP bag"))
    for args, hint in cases:
        p = run(*args, cwd=tmp_path)
        assert "rcl" not in p.stderr and "[INFO]" not in p.stderr, p.stderr  # ROS never started
        assert_one_line_error(p, hint)
    assert not (tmp_path / "bag").exists()


@pytest.mark.parametrize("prog, sentence", [("ivrl_record", "PyPI)."), ("ivrl_replay", "play``.")])
def test_record_and_replay_help_is_whole_sentences_with_defaults(tmp_path, prog, sentence):
    out = run(prog, "--help", cwd=tmp_path)
    assert out.returncode == 0
    description = out.stdout.split("\n\n")[1]
    assert description.rstrip().endswith(sentence), description
    assert re.search(r"\(default:\s+lockstep\)|\(default:\s+1\.0\)", out.stdout), out.stdout


# ------------------------------------------------------------------------- agent_node
@pytest.mark.slow
@pytest.mark.parametrize(
    "backend, name, hint",
    [
        ("torch", "policy.onnx", "onnx backend"),
        ("onnx", "checkpoint.pt", "backend torch"),
        ("torch", "garbage.pt", "not a torch file"),
    ],
)
def test_agent_node_refuses_the_wrong_policy_file_cleanly(files, tmp_path, backend, name, hint):
    cmd = [exe("agent_node"), "--ros-args", "-r", "__ns:=/ugv_0"]
    cmd += ["-p", f"backend:={backend}", "-p", f"checkpoint:={files / name}"]
    t0 = time.monotonic()
    p = subprocess.run(
        cmd, env=ros_env(unique_domain_id()), capture_output=True, text=True, timeout=120
    )
    assert p.returncode != 0 and time.monotonic() - t0 < 120
    assert "Traceback" not in p.stderr and "Unpickling" not in p.stderr, p.stderr
    assert hint in p.stderr, p.stderr
