"""The fast trainer: VecEnv collection gives the same episodes as single envs, feed-forward
updates on live rows only give the same losses, minibatches split a batch exactly, and the fast
setting trains end to end."""

import json

import numpy as np
import pytest
import torch

from ivrl_ros.learning.acting import Actor
from ivrl_ros.learning.algo_config import IVDACConfig, ModelConfig
from ivrl_ros.learning.config import build_train_config
from ivrl_ros.learning.learners import make_learner
from ivrl_ros.learning.runner import EnvFactory, EpisodeRunner, InprocArenas, VecArenas
from ivrl_ros.learning.train import main
from sim.config import ConfigError

pytestmark = pytest.mark.timeout(300)
SCENARIO = "heterogeneous_melee"


def _collect(arenas, arch="gru", seed=0, frames=1):
    info = arenas_info()
    torch.manual_seed(seed)
    actor = Actor(IVDACConfig(model=ModelConfig(arch=arch, frames=frames)), info)
    actor.seed(seed)
    batch, stats = EpisodeRunner(arenas, actor, info).run(seeds=[101, 102, 103])
    return actor, batch, stats


def arenas_info():
    import sim

    return sim.make_env(SCENARIO).get_env_info()


def test_vec_arenas_give_the_same_episodes_as_single_envs():
    _, b1, s1 = _collect(InprocArenas(EnvFactory(SCENARIO, {"episode_limit": 30}), 3, 0))
    _, b2, s2 = _collect(VecArenas(SCENARIO, 3, 0, {"episode_limit": 30}))
    for f in (
        "obs",
        "state",
        "avail",
        "actions",
        "needs_w",
        "utilities",
        "extrinsic",
        "terminated",
        "mask",
    ):
        assert torch.equal(getattr(b1, f), getattr(b2, f)), f
    np.testing.assert_array_equal(s1.length, s2.length)
    np.testing.assert_array_equal(s1.enemies_killed, s2.enemies_killed)


def test_vec_arenas_reject_a_wrong_live_set():
    arenas = VecArenas(SCENARIO, 2, 0)
    arenas.reset()
    with pytest.raises(ValueError, match="not over"):
        arenas.step([1], np.ones((1, 5), dtype=np.int64))


@pytest.mark.parametrize("frames", [1, 3])
def test_feed_forward_losses_on_live_rows_equal_the_full_computation(frames):
    actor, batch, _ = _collect(
        VecArenas(SCENARIO, 3, 0, {"episode_limit": 40}), arch="mlp", frames=frames
    )
    learner = make_learner(actor, actor.env_info, actor.config)
    alive = batch.avail[..., 1:].sum(-1) > 0
    assert 0 < alive.float().mean() < 1  # dead robots / padding are skipped
    logits_p, z_p = actor.sequence_outputs(batch.obs, alive)
    logits_f, z_f = actor.sequence_outputs(batch.obs)
    torch.testing.assert_close(logits_p[alive], logits_f[alive])
    torch.testing.assert_close(z_p[alive], z_f[alive])
    assert logits_p[~alive].abs().sum() == 0
    v_p = learner.utility_values(batch.obs, live=alive)
    torch.testing.assert_close(v_p[alive], learner.utility_values(batch.obs)[alive])


def test_truncated_bptt_keeps_the_outputs_and_cuts_the_gradient():
    from ivrl_ros.learning.networks import Trunk

    torch.manual_seed(0)
    full = Trunk(6, 16, 3, "gru")
    cut = Trunk(6, 16, 3, "gru", bptt_window=4)
    cut.load_state_dict(full.state_dict())
    x = torch.randn(5, 11, 6, requires_grad=True)  # 11 steps: windows 4 + 4 + 3
    y_full, h_full = full(x)
    y_cut, h_cut = cut(x)
    torch.testing.assert_close(y_cut, y_full)  # same forward values
    torch.testing.assert_close(h_cut, h_full)
    # the gradient of the last output reaches the inputs of its own window only
    (g_cut,) = torch.autograd.grad(y_cut[:, -1].sum(), x)
    (g_full,) = torch.autograd.grad(y_full[:, -1].sum(), x)
    assert g_cut[:, :8].abs().sum() == 0 and g_full[:, :8].abs().sum() > 0
    torch.testing.assert_close(g_cut[:, 10], g_full[:, 10])
    # a window as long as the sequence is plain BPTT
    whole = Trunk(6, 16, 3, "gru", bptt_window=11)
    whole.load_state_dict(full.state_dict())
    (g_whole,) = torch.autograd.grad(whole(x)[0][:, -1].sum(), x)
    torch.testing.assert_close(g_whole, g_full)


def test_truncated_bptt_skips_the_windows_no_loss_reads():
    actor, batch, _ = _collect(VecArenas(SCENARIO, 3, 0, {"episode_limit": 40}))
    cut = Actor(IVDACConfig(model=ModelConfig(bptt_window=4)), actor.env_info)
    cut.load_state_dict(actor.state_dict())
    alive = batch.avail[..., 1:].sum(-1) > 0
    assert 0 < alive.float().mean() < 1
    window_rows = []
    for net in cut.policy.nets:  # rows of the windowed GRU calls
        net.rnn.register_forward_hook(
            lambda m, inp, out: (
                window_rows.append(inp[0].shape[0]) if torch.is_grad_enabled() else None
            )
        )
    logits_f, _ = actor.sequence_outputs(batch.obs)
    logits_c, _ = cut.sequence_outputs(batch.obs, alive)
    torch.testing.assert_close(logits_c[alive], logits_f[alive])
    # only the windows with a live step ran: dead robots' windows and padding were skipped
    rows = alive.permute(0, 2, 1).reshape(-1, alive.shape[1])
    padded = torch.cat([rows, rows.new_zeros(rows.shape[0], -rows.shape[1] % 4)], 1)
    n_read = int(padded.reshape(rows.shape[0], -1, 4).any(-1).sum())
    assert sum(window_rows) == n_read < padded.numel() // 4


def test_bptt_window_and_frames_are_checked():
    with pytest.raises(ConfigError, match="bptt_window"):
        ModelConfig(bptt_window=-1)
    with pytest.raises(ConfigError, match="frames"):
        ModelConfig(arch="mlp", frames=0)
    with pytest.raises(ConfigError, match="GRU has its own memory"):
        ModelConfig(frames=2)


def test_minibatches_split_a_batch_exactly():
    _, batch, _ = _collect(InprocArenas(EnvFactory(SCENARIO, {"episode_limit": 25}), 3, 0))
    grouped = batch.minibatches(1, by_length=True)
    lengths = [int(p.mask.sum()) for p in grouped]
    assert lengths == sorted(lengths)  # grouped by length, shortest first
    parts = batch.minibatches(1)
    assert sum(p.env_steps for p in parts) == batch.env_steps
    for b, p in enumerate(parts):  # collection order
        T = int(p.mask.sum())
        assert p.actions.shape[1] == T and p.obs.shape[1] == T + 1  # padded to its own length
        assert torch.equal(p.obs[0], batch.obs[b, : T + 1])
        assert torch.equal(p.actions[0], batch.actions[b, :T])


def test_concat_of_minibatches_is_the_batch():
    _, batch, _ = _collect(InprocArenas(EnvFactory(SCENARIO), 3, 0))  # 47, 39, 59 steps
    batch.behaviour_logp = torch.randn(batch.actions.shape) * batch.mask[..., None]  # 0 on padding
    parts = batch.minibatches(1)
    assert len({p.actions.shape[1] for p in parts}) > 1  # different lengths: padding is exercised
    joined = type(batch).concat(parts)
    for f, v in vars(batch).items():
        assert torch.equal(getattr(joined, f), v), f
    parts[0].behaviour_logp = None  # kept only if every part has it
    assert type(batch).concat(parts).behaviour_logp is None


def test_minibatch_config_is_checked(tmp_path):
    with pytest.raises(ConfigError, match="minibatch_episodes"):
        build_train_config(
            None, "ivdac_mix", SCENARIO, 0, ["batch_episodes=8", "minibatch_episodes=3"]
        )
    with pytest.raises(ConfigError, match="vec_mode"):
        build_train_config(None, "ivdac_mix", SCENARIO, 0, ["vec_mode=batchd"])


def test_minibatch_vtrace_corrects_the_later_updates_of_a_batch(tmp_path):
    import sim
    from ivrl_ros.learning.acting import behaviour_log_probs
    from ivrl_ros.learning.train import Trainer

    def after_one_batch(vtrace: bool, minibatch: int):
        cfg = build_train_config(
            None,
            "ivdac_mix_ff",
            SCENARIO,
            0,
            [
                "vec_mode=batched",
                "batch_episodes=4",
                f"minibatch_episodes={minibatch}",
                f"minibatch_vtrace={str(vtrace).lower()}",
                f"runs_dir={tmp_path}",
                "tensorboard=false",
                "progress=false",
                "algo.needs_warmup_steps=0",
                f"run_name=v{vtrace}_{minibatch}",
            ],
        )
        t = Trainer(cfg)
        batch, _ = t.runner.run(greedy=False, seeds=[sim.episode_seed(0, e) for e in range(4)])
        acted = behaviour_log_probs(t.actor, batch)
        t.update(batch)
        params = torch.cat([p.detach().flatten() for p in t.actor.parameters()])
        return params, batch, acted

    plain, b0, _ = after_one_batch(False, 2)
    corrected, b1, acted = after_one_batch(True, 2)
    assert b0.behaviour_logp is None
    torch.testing.assert_close(b1.behaviour_logp, acted)  # the policy that collected
    assert not torch.allclose(plain, corrected)  # the 2nd update saw rho != 1
    # one update per batch is on-policy: the log-probabilities change nothing (rho = c = 1)
    torch.testing.assert_close(after_one_batch(False, 4)[0], after_one_batch(True, 4)[0])


def test_fast_setting_trains_end_to_end(tmp_path):
    run = tmp_path / "fast"
    assert (
        main(
            [
                "--algo",
                "ivdac_mix_ff",
                "--scenario",
                SCENARIO,
                "--run-dir",
                str(run),
                "--set",
                "vec_mode=batched",
                "--set",
                "batch_episodes=8",
                "--set",
                "minibatch_episodes=4",
                "--set",
                "total_env_steps=600",
                "--set",
                "eval_every=300",
                "--set",
                "eval_episodes=4",
                "--set",
                "log_every=100",
                "--set",
                "tensorboard=false",
                "--set",
                "progress=false",
            ]
        )
        == 0
    )
    s = json.loads((run / "summary.json").read_text())
    assert s["env_steps"] >= 600
    # two gradient steps per collected batch
    assert s["updates"] == 2 * (s["episodes"] // 8)
    actor = Actor.from_checkpoint(run / "checkpoint.pt")
    assert actor.config.model.arch == "mlp" and actor.version == s["updates"]


def test_train_fast_yaml_is_the_fast_setting(tmp_path):
    from ivrl_ros.learning.config import CONFIG_DIR

    run = tmp_path / "fast_yaml"
    assert (
        main(
            [
                "--config",
                str(CONFIG_DIR / "train_fast.yaml"),
                "--scenario",
                SCENARIO,
                "--run-dir",
                str(run),
                "--set",
                "total_env_steps=1000",
                "--set",
                "eval_every=1000",
                "--set",
                "eval_episodes=2",
                "--set",
                "tensorboard=false",
                "--set",
                "progress=false",
            ]
        )
        == 0
    )
    s = json.loads((run / "summary.json").read_text())
    assert s["updates"] == 4 * (s["episodes"] // 32) >= 4  # 4 updates of 8 per 32 episodes
    actor = Actor.from_checkpoint(run / "checkpoint.pt")
    assert actor.config.name == "ivdac_mix_fast"
    assert (actor.config.model.arch, actor.frames, actor.hidden_dim) == (
        "mlp",
        3,
        2 * actor.obs_dim,
    )
