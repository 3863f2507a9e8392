"""Training / algorithm config: typed, unknown keys rejected, precedence of the layers."""
import pytest

from ivrl_ros.learning.config import ALGO_DIR, CONFIG_DIR, build_train_config
from sim.config import ConfigError


def test_default_train_yaml_and_every_algorithm_file_load():
    names = sorted(p.stem for p in ALGO_DIR.glob("*.yaml"))
    assert {"ivdac_mix", "ivdac_sum", "vdac_mix", "vdac_sum", "ivrl_coward", "ivrl_neutral",
            "ivrl_reckless"} <= set(names)
    for n in names:
        cfg = build_train_config(CONFIG_DIR / "train.yaml", algorithm=n)
        assert cfg.algo.name == n


def test_precedence_flags_and_overrides():
    cfg = build_train_config(CONFIG_DIR / "train.yaml", algorithm="vdac_sum", scenario="heterogeneous_melee",
                             seed=3, overrides=["algo.lr=0.001", "total_env_steps=1000", "algo.model.hidden=32"])
    assert (cfg.algo.mixer, cfg.algo.needs, cfg.scenario, cfg.seed) == ("sum", "none", "heterogeneous_melee", 3)
    assert cfg.algo.lr == 0.001 and cfg.total_env_steps == 1000 and cfg.algo.model.hidden == 32
    assert cfg.algo.model.arch == "gru"


@pytest.mark.parametrize("override, match", [
    ("algo.lrr=0.1", "lrr"),
    ("batch_episode=3", "batch_episode"),
    ("algo.model.hiden=3", "hiden"),
    ("algo.target=montecarlo", "target"),
    ("algo.lr=fast", "lr"),
    ("algo.needs_grad=score", "dirichlet"),
    ("algo.td_lambda=1.5", "td_lambda"),
    ("algo.n_step=0", "n_step"),
])
def test_bad_keys_and_values_rejected(override, match):
    with pytest.raises(ConfigError, match=match):
        build_train_config(CONFIG_DIR / "train.yaml", overrides=[override])


def test_unknown_algorithm():
    with pytest.raises(ConfigError, match="unknown algorithm"):
        build_train_config(CONFIG_DIR / "train.yaml", algorithm="ppo_magic")
