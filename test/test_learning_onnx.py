"""The ONNX export of the Actor's network step against the torch Actor, the shared selection
code, and the ONNX policy blob (no ROS)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import sim
from ivrl_ros.learning.algo_config import algo_with_overrides
from ivrl_ros.learning.deploy import blobs
from ivrl_ros.learning.deploy.onnx_export import export_actor
from ivrl_ros.learning.deploy.onnx_policy import OnnxModelError, OnnxPolicy
from ivrl_ros.learning.selection import PolicyOutputError, StepOutputs, check_outputs, select
from ivrl_ros.learning.training_state import new_actor

SCENARIO = "heterogeneous_melee"
VARIANTS = {  # the default (GRU, learned needs), MLP, frame-stacking MLP, fixed, no needs
    "ivdac_mix": ("ivdac_mix", []),
    "coward": ("ivrl_coward", []),
    "mlp": ("ivdac_mix", ["model.arch=mlp"]),
    "mlp_frames": ("ivdac_mix", ["model.arch=mlp", "model.frames=3"]),
    "vdac_mix": ("vdac_mix", []),
}


def _actor(variant: str, seed: int = 0):
    name, overrides = VARIANTS[variant]
    actor = new_actor(SCENARIO, algo_with_overrides(name, overrides), seed=seed, version=3)
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():  # away from the near-constant fresh needs head: outputs that differ
        for p in actor.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=g))
    return actor


def _recorded_observations(actor, n_steps: int = 1000):
    """(obs, avail, agent ids, episode start) of every live robot's step, played by the torch
    actor sampling in the arena: 1000 recorded observations."""
    env = sim.make_env(SCENARIO, seed=0)
    rows, episode = [], 0
    while len(rows) < n_steps:
        env.reset(seed=episode)
        h = actor.initial_hidden(env.n_agents)
        done, first = False, True
        while not done and len(rows) < n_steps:
            obs = np.asarray(env.get_obs(), np.float32)
            avail = np.asarray(env.get_avail_actions(), np.float32)
            ids = np.arange(env.n_agents)
            a, _, h = actor.act_torch(
                torch.from_numpy(obs), torch.from_numpy(avail), torch.from_numpy(ids), h
            )
            for i in ids:
                if avail[i, 1:].any() and len(rows) < n_steps:
                    rows.append((obs[i], avail[i], int(i), first))
            first = False
            _, done, _ = env.step(a.numpy())
        episode += 1
    return rows


def _rollout(policy, rows):
    """Each robot's own recurrent state carried over its steps, as agent_node does."""
    h, outs = {}, []
    for obs, avail, i, first in rows:
        if first:
            h = {}
        out = policy.step(
            obs[None],
            avail[None],
            np.array([i]),
            h.get(i, np.zeros((1, policy.hidden_dim), np.float32)),
        )
        h[i] = out.hidden
        outs.append(out)
    return outs


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_onnx_step_matches_torch_on_1000_recorded_observations(variant):
    actor = _actor(variant)
    onnx_policy = OnnxPolicy(export_actor(actor))
    assert (onnx_policy.version, onnx_policy.obs_dim, onnx_policy.hidden_dim) == (
        3,
        actor.obs_dim,
        actor.hidden_dim,
    )
    rows = _recorded_observations(actor)
    torch_out, onnx_out = _rollout(actor, rows), _rollout(onnx_policy, rows)
    rng = np.random.default_rng(0)
    greedy_t = [select(o, True, rng) for o in torch_out]
    greedy_o = [select(o, True, rng) for o in onnx_out]
    assert [int(a[0]) for a, _ in greedy_t] == [int(a[0]) for a, _ in greedy_o]
    for f in ("probs", "needs_mean", "hidden"):
        t = np.concatenate([getattr(o, f) for o in torch_out])
        x = np.concatenate([getattr(o, f) for o in onnx_out])
        assert np.abs(t - x).max(initial=0.0) <= 1e-5, (f, float(np.abs(t - x).max(initial=0.0)))
    assert len({tuple(w[0].round(3)) for _, w in greedy_t}) > 10 or variant in (
        "vdac_mix",
        "coward",
    )


def test_sampling_draws_the_same_actions_from_both_backends():
    """Same outputs (within 1e-5) + the one selection code + the same seed: the same draws."""
    actor = _actor("ivdac_mix", seed=1)
    rows = _recorded_observations(actor)
    onnx_policy = OnnxPolicy(export_actor(actor))
    draws = []
    for outs in (_rollout(actor, rows), _rollout(onnx_policy, rows)):
        rng = np.random.default_rng(7)
        draws.append([select(o, False, rng) for o in outs])
    acts_t = np.array([int(a[0]) for a, _ in draws[0]])
    acts_o = np.array([int(a[0]) for a, _ in draws[1]])
    assert (acts_t == acts_o).mean() >= 0.998  # a draw within 1e-5 of a boundary may differ
    for (_, w_t), (_, w_o) in zip(draws[0], draws[1]):
        assert np.abs(w_t - w_o).max() < 1e-3
    assert len(set(acts_t.tolist())) > 3  # it samples, not argmax


def test_selection_samples_from_probs_and_keeps_the_needs_weights():
    probs = np.array([[0.1, 0.0, 0.6, 0.3]], np.float32)
    needs = np.array([[0.25, 0.75]], np.float32)
    out = StepOutputs(np.log(np.maximum(probs, 1e-30)), probs, needs, np.zeros((1, 0), np.float32))
    rng = np.random.default_rng(0)
    draws = [select(out, False, rng) for _ in range(20000)]
    freq = np.bincount([int(a[0]) for a, _ in draws], minlength=4) / len(draws)
    assert freq[1] == 0 and np.abs(freq - probs[0]).max() < 0.015
    assert all(np.array_equal(w, needs) for _, w in draws)  # the weights are deterministic
    a, w = select(out, True, rng)
    assert int(a[0]) == 2 and np.allclose(w, [[0.25, 0.75]])


def test_check_outputs_names_what_is_wrong():
    avail = np.array([[1, 0, 1]])
    check_outputs(np.array([2]), np.array([[0.5, 0.5]]), avail, np.zeros((1, 4)))
    for a, w, h, says in (
        (np.array([1]), [[0.5, 0.5]], None, "unavailable"),
        (np.array([3]), [[0.5, 0.5]], None, "unavailable"),
        (np.array([0]), [[0.9, 0.5]], None, "simplex"),
        (np.array([0]), [[np.nan, 1.0]], None, "not finite"),
        (np.array([0]), [[0.5, 0.5]], np.array([[np.inf]]), "hidden"),
    ):
        with pytest.raises(PolicyOutputError, match=says):
            check_outputs(a, np.array(w), avail, h)


def test_onnx_blob_is_framed_signed_and_refused_when_wrong():
    actor = _actor("ivdac_mix")
    model = export_actor(actor)
    key = b"k" * 32
    blob = blobs.encode_frame(model, 3, key, blobs.ONNX_MAGIC)
    assert blobs.decode_frame(blob, key, blobs.ONNX_MAGIC) == (3, model)
    with pytest.raises(blobs.WeightBlobError, match="signature mismatch"):
        blobs.decode_frame(blob, b"x" * 32, blobs.ONNX_MAGIC)
    with pytest.raises(blobs.WeightBlobError, match="unsigned"):
        blobs.decode_frame(
            blobs.encode_frame(model, 3, None, blobs.ONNX_MAGIC), key, blobs.ONNX_MAGIC
        )
    with pytest.raises(blobs.WeightBlobError, match="a weight blob"):
        blobs.decode_frame(actor.weights_blob(), None, blobs.ONNX_MAGIC)
    flipped = bytearray(blob)
    flipped[-10] ^= 1
    with pytest.raises(blobs.WeightBlobError, match="checksum"):
        blobs.decode_frame(bytes(flipped), key, blobs.ONNX_MAGIC)


def test_onnx_policy_refuses_models_it_cannot_act_with():
    with pytest.raises(OnnxModelError, match="not loadable"):
        OnnxPolicy(b"\x08\x01garbage")
    import onnx

    model = onnx.load_from_string(export_actor(_actor("ivdac_mix")))
    del model.metadata_props[:]
    with pytest.raises(OnnxModelError, match="no 'ivrl_ros' metadata"):
        OnnxPolicy(model.SerializeToString())
    bad = _actor("ivdac_mix")
    with torch.no_grad():
        bad.policy.nets[0].head.bias.fill_(float("nan"))
    with pytest.raises(OnnxModelError, match="non-finite logits"):
        OnnxPolicy(export_actor(bad))
    # a damaged byte in the metadata string: ONNX Runtime loads the model, its strings are no
    # UTF-8 (found by the agent's ONNX fuzz test; before, an unexpected UnicodeDecodeError)
    damaged = bytearray(export_actor(_actor("ivdac_mix")))
    damaged[damaged.rfind(b'"policy_version"') + 1] = 0xFF
    with pytest.raises(OnnxModelError, match="metadata unusable .*utf-8"):
        OnnxPolicy(bytes(damaged))


def test_ivrl_export_writes_a_model_the_onnx_backend_loads(tmp_path, capsys):
    from ivrl_ros.learning.deploy import onnx_export
    from ivrl_ros.learning.training_state import TrainingState

    actor = _actor("ivdac_mix")
    TrainingState(actor).save(tmp_path / "run" / "checkpoint.pt")
    assert onnx_export.main([str(tmp_path / "run"), "-o", str(tmp_path / "policy.onnx")]) == 0
    assert "policy version 3" in capsys.readouterr().out
    policy = OnnxPolicy((tmp_path / "policy.onnx").read_bytes())
    assert policy.version == 3 and policy.env_info["agent_names"] == actor.env_info["agent_names"]
    assert onnx_export.main([str(tmp_path / "nothing"), "-o", str(tmp_path / "x.onnx")]) == 2
    assert "no such checkpoint" in capsys.readouterr().err
    assert not (tmp_path / "x.onnx").exists()


def test_value_learner_explores_epsilon_greedily_on_both_backends():
    actor = new_actor("homogeneous_long_range", "qmix", seed=0)
    actor.epsilon.fill_(0.3)
    onnx = OnnxPolicy(export_actor(actor))
    assert onnx.epsilon == pytest.approx(0.3)
    n = 20_000
    obs = np.zeros((n, actor.obs_dim), np.float32)
    avail = np.zeros((n, actor.n_actions), np.float32)
    avail[:, [1, 2, 3]] = 1.0
    ids = np.zeros(n, np.int64)
    for backend in (actor, onnx):
        out = backend.step(obs, avail, ids, np.zeros((n, actor.hidden_dim), np.float32))
        assert out.epsilon == pytest.approx(0.3)
        best = int(out.logits[0].argmax())
        a, _ = select(out, greedy=False, rng=np.random.default_rng(0))
        freq = np.bincount(a, minlength=actor.n_actions) / n
        assert freq[best] == pytest.approx(0.7 + 0.1, abs=0.015)  # argmax + its uniform share
        assert freq[[k for k in (1, 2, 3) if k != best]] == pytest.approx([0.1, 0.1], abs=0.015)
        assert freq.sum() == pytest.approx(freq[[1, 2, 3]].sum())  # only available actions


def test_behaviour_log_prob_is_the_log_of_what_select_drew_from():
    from ivrl_ros.learning.selection import behaviour_log_prob

    logits = np.array([[-1e10, 0.0, 1.0, 2.0]], np.float32)
    probs = np.exp(logits - logits.max()) * (logits > -1e9)
    probs = (probs / probs.sum()).astype(np.float32)
    out = StepOutputs(logits, probs, np.ones((1, 1), np.float32), np.zeros((1, 0), np.float32))
    a = np.array([2])
    assert behaviour_log_prob(out, a, greedy=False)[0] == pytest.approx(np.log(probs[0, 2]))
    assert behaviour_log_prob(out, a, greedy=True)[0] == 0.0
    eps = StepOutputs(logits, probs, out.needs_mean, out.hidden, epsilon=0.3)
    assert behaviour_log_prob(eps, np.array([3]), False)[0] == pytest.approx(np.log(0.7 + 0.1))
    assert behaviour_log_prob(eps, np.array([1]), False)[0] == pytest.approx(np.log(0.1))
