"""Training / algorithm config: typed, unknown keys rejected, precedence of the layers; one
config family per learner whose defaults are its named algorithm; round trips through dicts,
JSON, checkpoints and actor specs; ``ivrl_train --list``."""

import json
import math

import pytest
import torch

from ivrl_ros.learning.algo_config import (
    ALGO_DIR,
    ALGO_FAMILIES,
    COMAConfig,
    IA2CConfig,
    IVDACConfig,
    MAPPOConfig,
    ValueConfig,
    VDACConfig,
    algo_from_dict,
    algo_with_overrides,
    load_algo,
)
from ivrl_ros.learning.config import CONFIG_DIR, TrainConfig, build_train_config, to_dict
from ivrl_ros.learning.learners import LEARNERS
from sim.config import ConfigError, from_dict

SUPPORTED = {
    "ivdac_mix",
    "ivdac_sum",
    "ivdac_mix_paper",
    "ivdac_mix_ff",
    "ivdac_mix_fast",
    "vdac_mix",
    "vdac_sum",
    "ivrl_coward",
    "ivrl_neutral",
    "ivrl_reckless",
    "ia2c",
    "coma",
    "vdn",
    "qmix",
    "mappo",
}


def test_default_train_yaml_and_every_algorithm_file_load():
    names = sorted(p.stem for p in ALGO_DIR.glob("*.yaml"))
    assert set(names) == SUPPORTED  # a new algorithm file joins the supported set here
    for n in names:
        cfg = build_train_config(CONFIG_DIR / "train.yaml", algorithm=n)
        assert cfg.algo.name == n


def test_precedence_flags_and_overrides():
    cfg = build_train_config(
        CONFIG_DIR / "train.yaml",
        algorithm="vdac_sum",
        scenario="heterogeneous_melee",
        seed=3,
        overrides=["algo.lr=0.001", "total_env_steps=1000", "algo.model.hidden=32"],
    )
    assert (cfg.algo.mixer, cfg.algo.needs, cfg.scenario, cfg.seed) == (
        "sum",
        "none",
        "heterogeneous_melee",
        3,
    )
    assert cfg.algo.lr == 0.001 and cfg.total_env_steps == 1000 and cfg.algo.model.hidden == 32
    assert cfg.algo.model.arch == "gru"


@pytest.mark.parametrize(
    "override, match",
    [
        ("algo.lrr=0.1", "lrr"),
        ("batch_episode=3", "batch_episode"),
        ("algo.model.hiden=3", "hiden"),
        ("algo.target=montecarlo", "target"),
        ("algo.lr=fast", "lr"),
        ("algo.needs_grad=score", "needs_grad"),
        ("algo.td_lambda=1.5", "td_lambda"),
        ("algo.n_step=0", "n_step"),
        ("ray_workers=0", "ray_workers"),
        ("max_policy_lag=-1", "max_policy_lag"),
        ("ray_sync=true", "ray_sync"),  # 2 workers share a batch of 1 episode
        ("algo.needs_lr_scale=0", "needs_lr_scale"),
        ("eval_envs=-1", "eval_envs"),
    ],
)
def test_bad_keys_and_values_rejected(override, match):
    with pytest.raises(ConfigError, match=match):
        build_train_config(
            CONFIG_DIR / "train.yaml",
            overrides=[override]
            + (["batch_episodes=1"] if override.startswith("ray_sync") else []),
        )


def test_unknown_algorithm():
    with pytest.raises(ConfigError, match="unknown algorithm"):
        build_train_config(CONFIG_DIR / "train.yaml", algorithm="ppo_magic")


def test_an_algorithm_file_can_extend_a_base(tmp_path):
    (tmp_path / "parent.yaml").write_text(
        "name: parent\nlr: 0.001\nneeds: fixed\nmodel: {hidden: 32}\n"
    )
    (tmp_path / "child.yaml").write_text("base: parent\nlr: 0.002\nmodel: {arch: mlp}\n")
    cfg = build_train_config(None, algorithm=str(tmp_path / "child.yaml"))
    assert (cfg.algo.name, cfg.algo.lr, cfg.algo.needs) == ("child", 0.002, "fixed")
    assert (cfg.algo.model.hidden, cfg.algo.model.arch) == (32, "mlp")  # nested blocks merge
    (tmp_path / "parent.yaml").write_text("base: child\n")
    with pytest.raises(ConfigError, match="cycle"):
        build_train_config(None, algorithm=str(tmp_path / "child.yaml"))
    (tmp_path / "orphan.yaml").write_text("base: no_such_algorithm\n")
    with pytest.raises(
        ConfigError, match="orphan.yaml: base 'no_such_algorithm': unknown algorithm"
    ):
        build_train_config(None, algorithm=str(tmp_path / "orphan.yaml"))


def test_the_variants_are_the_default_with_what_they_change():
    default = vars(build_train_config(None, algorithm="ivdac_mix").algo)
    assert (default["needs_grad"], default["beta_extrinsic"]) == ("mirror", 5.0)
    assert default["entropy_anneal_steps"] == 250_000

    def changes(name: str) -> dict:
        algo = vars(build_train_config(None, algorithm=name).algo)
        return {k: v for k, v in algo.items() if v != default[k]}

    assert changes("ivdac_mix_paper") == {
        "name": "ivdac_mix_paper",
        "needs_grad": "advantage",
        "needs_lr_scale": 1.0,
        "needs_warmup_steps": 0,
        "beta_extrinsic": 0.0,
        "entropy_anneal_steps": 0,
    }
    assert changes("ivdac_sum") == {"name": "ivdac_sum", "mixer": "sum"}
    fast = changes("ivdac_mix_fast")
    assert set(fast) == {"name", "model"}
    assert (fast["model"].arch, fast["model"].frames) == ("mlp", 3)


def test_algo_with_overrides_is_typed_and_rejects_typos():
    from ivrl_ros.learning.algo_config import algo_with_overrides

    algo = algo_with_overrides("ivdac_mix", ["lr=0.001", "model.hidden=32"])
    assert (algo.lr, algo.model.hidden, algo.needs_grad) == (0.001, 32, "mirror")
    with pytest.raises(ConfigError, match="lrr"):
        algo_with_overrides("ivdac_mix", ["lrr=0.001"])
    with pytest.raises(ConfigError, match="lr"):
        algo_with_overrides("ivdac_mix", ["lr=fast"])


FAMILY_DEFAULTS = {  # each family's dataclass defaults are this algorithm file
    IVDACConfig: "ivdac_mix",
    VDACConfig: "vdac_mix",
    ValueConfig: "qmix",
    MAPPOConfig: "mappo",
    COMAConfig: "coma",
    IA2CConfig: "ia2c",
}


@pytest.mark.parametrize("family", FAMILY_DEFAULTS, ids=lambda c: c.__name__)
def test_a_familys_defaults_are_its_named_algorithm(family):
    assert family() == algo_from_dict(load_algo(FAMILY_DEFAULTS[family]))
    assert ALGO_FAMILIES[family().learner] is family


def test_every_algorithm_file_resolves_to_its_learners_family():
    for name in SUPPORTED:
        algo = algo_from_dict(load_algo(name))
        assert type(algo) is ALGO_FAMILIES[algo.learner] and algo.learner in LEARNERS, name
    assert type(algo_from_dict(load_algo("vdn"))) is ValueConfig
    assert algo_from_dict(load_algo("vdac_mix")).needs == "none"


@pytest.mark.parametrize(
    "algorithm, key",
    [("ivdac_mix", "ppo_epochs"), ("vdac_mix", "needs_grad"), ("mappo", "mixer"), ("qmix", "lrr")],
)
def test_a_key_the_learner_does_not_have_is_an_error_naming_the_learner(algorithm, key):
    learner = load_algo(algorithm)["learner"]
    with pytest.raises(
        ConfigError, match=rf"learner '{learner}': algo: unknown key\(s\) \['{key}'\]"
    ):
        build_train_config(None, algorithm=algorithm, overrides=[f"algo.{key}=1"])
    with pytest.raises(ConfigError, match="unknown learner 'ppo'.*known"):
        algo_from_dict({"learner": "ppo"})


@pytest.mark.parametrize("name", sorted(SUPPORTED))
def test_an_algorithm_round_trips_through_its_dict_and_json(name):
    algo = algo_from_dict(load_algo(name))
    assert algo_from_dict(to_dict(algo)) == algo
    assert algo_from_dict(json.loads(json.dumps(to_dict(algo)))) == algo
    run = build_train_config(CONFIG_DIR / "train.yaml", algorithm=name)
    assert from_dict(TrainConfig, to_dict(run)) == run  # a run's config.yaml (--resume)


@pytest.mark.parametrize("name", ["ivdac_mix", "ivrl_coward", "vdac_sum", "qmix", "mappo"])
def test_checkpoints_and_actor_specs_carry_the_algorithm(tmp_path, name):
    from ivrl_ros.learning.acting import Actor
    from ivrl_ros.learning.training_state import (
        TrainingState,
        actor_from_spec,
        actor_spec,
    )

    state = TrainingState.fresh("heterogeneous_melee", name, seed=0)
    spec = json.loads(json.dumps(actor_spec(state.actor)))  # as on /trainer/actor_spec
    assert actor_from_spec(spec).config == state.algo
    state.save(tmp_path / "checkpoint.pt")
    back = TrainingState.from_checkpoint(tmp_path / "checkpoint.pt")
    assert back.algo == state.algo and type(back.learner) is type(state.learner)
    assert Actor.from_checkpoint(tmp_path / "checkpoint.pt").config == state.algo


def test_ivrl_train_list_names_every_algorithm_and_scenario(capsys):
    import sim
    from ivrl_ros.learning.train import main

    assert main(["--list"]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line for line in out if line.startswith("  ")}
    assert set(rows) == SUPPORTED | set(sim.SCENARIOS)
    assert all(len(line.split(None, 1)) == 2 for line in rows.values())  # each says what it is
    assert "the default" in rows["ivdac_mix"]


@pytest.mark.parametrize("name", sorted(SUPPORTED))
def test_every_algorithm_file_trains_a_step_on_a_scenario(name):
    from ivrl_ros.learning.runner import EnvFactory, EpisodeRunner, InprocArenas
    from ivrl_ros.learning.training_state import TrainingState

    state = TrainingState.fresh("heterogeneous_melee", name, seed=0)
    if state.algo.learner == "q":
        state = TrainingState.fresh(
            "heterogeneous_melee", algo_with_overrides(name, ["replay_batch=2"]), seed=0
        )
    arenas = InprocArenas(EnvFactory("heterogeneous_melee"), 2, 0)
    try:
        batch, _ = EpisodeRunner(arenas, state.actor, state.env_info).run()
    finally:
        arenas.close()
    before = [p.detach().clone() for p in state.learner.params]
    metrics = state.learner.update(batch)
    assert all(math.isfinite(v) for v in metrics.values()), metrics
    assert state.actor.version == 1
    assert any(not torch.equal(a, p) for a, p in zip(before, state.learner.params))
