"""Training / algorithm config: typed, unknown keys rejected, precedence of the layers."""

import pytest

from ivrl_ros.learning.config import ALGO_DIR, CONFIG_DIR, build_train_config
from sim.config import ConfigError


def test_default_train_yaml_and_every_algorithm_file_load():
    names = sorted(p.stem for p in ALGO_DIR.glob("*.yaml"))
    assert {
        "ivdac_mix",
        "ivdac_sum",
        "vdac_mix",
        "vdac_sum",
        "ivrl_coward",
        "ivrl_neutral",
        "ivrl_reckless",
    } <= set(names)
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
        ("algo.needs_grad=score", "dirichlet"),
        ("algo.td_lambda=1.5", "td_lambda"),
        ("algo.n_step=0", "n_step"),
        ("ray_workers=0", "ray_workers"),
        ("max_policy_lag=-1", "max_policy_lag"),
        ("ray_sync=true", "ray_sync"),  # 2 workers share a batch of 1 episode
        ("algo.needs_prior_lr_scale=0", "needs_prior_lr_scale"),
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


def test_the_needs_study_names_resolve_to_the_default_and_the_paper_form():
    default = build_train_config(None, algorithm="ivdac_mix").algo
    study = build_train_config(None, algorithm="ivdac_mix_mirror_ext").algo
    paper = build_train_config(None, algorithm="ivdac_mix_paper").algo
    ext5 = build_train_config(None, algorithm="ivdac_mix_ext5").algo
    noanneal = build_train_config(None, algorithm="ivdac_mix_noanneal").algo
    entanneal = build_train_config(None, algorithm="ivdac_mix_entanneal").algo
    assert (default.needs_grad, default.beta_extrinsic) == ("mirror", 5.0)
    assert (default.entropy_anneal_steps, default.entropy_anneal_final) == (250_000, 0.0)
    # the study's name for the anneal is the default since 2026-12-19
    assert {**vars(entanneal), "name": "ivdac_mix"} == vars(default)
    # the default of 2026-12-17 .. 2026-12-19: the same, without the entropy anneal
    unannealed = {**vars(default), "entropy_anneal_steps": 0}
    assert {**vars(noanneal), "name": "ivdac_mix"} == unannealed
    assert {**vars(ext5), "name": "ivdac_mix"} == unannealed
    # the study's default of 2026-12-10 .. 2026-12-17: the extrinsic reward at weight 1
    assert {**vars(study), "name": "ivdac_mix", "beta_extrinsic": 5.0} == unannealed
    assert study.beta_extrinsic == 1.0
    assert (
        paper.needs_grad,
        paper.beta_extrinsic,
        paper.needs_lr_scale,
        paper.needs_warmup_steps,
        paper.entropy_anneal_steps,
    ) == ("advantage", 0.0, 1.0, 0, 0)


def test_algo_with_overrides_is_typed_and_rejects_typos():
    from ivrl_ros.learning.config import algo_with_overrides

    algo = algo_with_overrides("ivdac_mix", ["lr=0.001", "model.hidden=32"])
    assert (algo.lr, algo.model.hidden, algo.needs_grad) == (0.001, 32, "mirror")
    with pytest.raises(ConfigError, match="lrr"):
        algo_with_overrides("ivdac_mix", ["lrr=0.001"])
    with pytest.raises(ConfigError, match="lr"):
        algo_with_overrides("ivdac_mix", ["lr=fast"])
