"""Training / algorithm config: typed, unknown keys rejected, precedence of the layers."""

import pytest

from ivrl_ros.learning.config import ALGO_DIR, CONFIG_DIR, build_train_config
from sim.config import ConfigError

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
    from ivrl_ros.learning.config import algo_with_overrides

    algo = algo_with_overrides("ivdac_mix", ["lr=0.001", "model.hidden=32"])
    assert (algo.lr, algo.model.hidden, algo.needs_grad) == (0.001, 32, "mirror")
    with pytest.raises(ConfigError, match="lrr"):
        algo_with_overrides("ivdac_mix", ["lrr=0.001"])
    with pytest.raises(ConfigError, match="lr"):
        algo_with_overrides("ivdac_mix", ["lr=fast"])
