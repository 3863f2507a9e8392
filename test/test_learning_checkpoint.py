"""Checkpoints (atomic, complete for an agent node) and weight blobs (WeightBlobError cases)."""

import hashlib
import os
import struct

import numpy as np
import pytest
import torch

from ivrl_ros.learning import checkpoint as ckpt
from ivrl_ros.learning.acting import Actor
from ivrl_ros.learning.algo_config import IVDACConfig, ModelConfig
from ivrl_ros.learning.checkpoint import WeightBlobError
from ivrl_ros.learning.config import to_dict

INFO = {
    "state_shape": 12,
    "obs_shape": 6,
    "n_actions": 7,
    "n_agents": 3,
    "episode_limit": 10,
    "n_needs": 4,
    "need_names": ["team", "safety", "damage", "kills"],
    "agent_names": ["ugv_0", "ugv_1", "ugv_2"],
    "agent_kinds": ["ugv"] * 3,
    "kind_names": ["ugv"],
    "scenario": "homogeneous_long_range",
}


def actor(seed=0, **model):
    torch.manual_seed(seed)
    return Actor(IVDACConfig(model=ModelConfig(**model)), INFO)


def obs_batch():
    return np.random.default_rng(0).normal(size=(3, 6)).astype(np.float32)


def avail():
    av = np.ones((3, 7), np.int8)
    av[:, 0] = 0
    return av


def test_checkpoint_round_trip(tmp_path):
    a = actor(1)
    a.version = 17
    data = {
        "policy_version": a.version,
        "algo": to_dict(a.config),
        "env_info": INFO,
        "needs_preset": None,
        "actor": a.state_dict(),
        "optimizer": {"x": torch.ones(2)},
    }
    p = ckpt.save_checkpoint(tmp_path / "c" / "checkpoint.pt", data)
    assert p.exists() and not [f for f in os.listdir(p.parent) if ".tmp" in f]
    b = Actor.from_checkpoint(p)
    assert b.version == 17
    assert b.env_info["obs_shape"] == 6
    x1 = a.act(obs_batch(), avail(), [0, 1, 2], None, greedy=True)
    x2 = b.act(obs_batch(), avail(), [0, 1, 2], None, greedy=True)
    np.testing.assert_array_equal(x1[0], x2[0])
    np.testing.assert_array_equal(x1[1], x2[1])
    # a run folder works as the path too
    assert Actor.from_checkpoint(tmp_path / "c").version == 17


def test_checkpoint_overwrite_is_atomic(tmp_path, monkeypatch):
    p = tmp_path / "checkpoint.pt"
    ckpt.save_checkpoint(p, {"policy_version": 1, "v": 1})

    def boom(*a, **k):
        raise KeyboardInterrupt("killed mid-write")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        ckpt.save_checkpoint(p, {"policy_version": 2, "v": 2})
    monkeypatch.undo()
    assert ckpt.load_checkpoint(p)["v"] == 1
    assert [f.name for f in tmp_path.iterdir()] == ["checkpoint.pt"]


def test_checkpoint_errors(tmp_path):
    with pytest.raises(ckpt.CheckpointError, match="no such"):
        ckpt.load_checkpoint(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ckpt.NotACheckpointError, match="not a checkpoint"):
        ckpt.load_checkpoint(bad)
    other = tmp_path / "other.pt"
    torch.save({"hello": 1}, other)
    with pytest.raises(ckpt.CheckpointError, match="not an ivrl_ros"):
        ckpt.load_checkpoint(other)


def test_blob_round_trip_and_version():
    a, b = actor(1), actor(2)
    a.version = 42
    blob = a.weights_blob()
    assert blob[:8] == ckpt.BLOB_MAGIC and ckpt.blob_version(blob) == 42
    assert b.load_weights_blob(blob) == 42 and b.version == 42
    for k, v in a.state_dict().items():
        torch.testing.assert_close(v, b.state_dict()[k])


def _rehash(blob, body):
    """``body`` under ``blob``'s header with a valid sha256 (of header fields + payload)."""
    magic, fmt, flags, ver, _, _, mac = struct.unpack_from(">8sHHQQ32s32s", blob)
    covered = struct.pack(">8sHHQQ", magic, fmt, flags, ver, len(body)) + body
    return (
        struct.pack(
            ">8sHHQQ32s32s",
            magic,
            fmt,
            flags,
            ver,
            len(body),
            hashlib.sha256(covered).digest(),
            mac,
        )
        + body
    )


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda b: b"XXXXXXXX" + b[8:], "magic"),
        (lambda b: b[:-10], "truncated"),
        (lambda b: b[:20], "truncated"),
        (lambda b: b + b"junk", "trailing"),
        (lambda b: b[:-1] + bytes([b[-1] ^ 0xFF]), "checksum"),
        (lambda b: b[:8] + struct.pack(">H", 99) + b[10:], "format"),
        (lambda b: _rehash(b, b"garbage payload"), "unreadable"),
        (lambda b: "a string", "must be bytes"),
    ],
)
def test_blob_malformed(mutate, match):
    a, b = actor(1), actor(2)
    before = {k: v.clone() for k, v in b.state_dict().items()}
    with pytest.raises(WeightBlobError, match=match):
        b.load_weights_blob(mutate(a.weights_blob()))
    for k, v in b.state_dict().items():  # nothing changed
        torch.testing.assert_close(v, before[k])
    assert b.version == 0


@pytest.mark.parametrize("other", [dict(hidden=32), dict(arch="mlp")])
def test_blob_arch_mismatch(other):
    with pytest.raises(WeightBlobError, match="does not fit"):
        actor(0).load_weights_blob(actor(0, **other).weights_blob())


def test_blob_shape_mismatch_with_same_signature():
    a = actor(0)
    payload = {"arch": a.arch_signature(), "state": dict(a.state_dict())}
    k = next(iter(payload["state"]))
    payload["state"][k] = torch.zeros(1)
    blob = ckpt.encode_blob(payload, 3)
    with pytest.raises(WeightBlobError, match="shape"):
        actor(1).load_weights_blob(blob)
    payload["state"].pop(k)
    with pytest.raises(WeightBlobError, match="missing"):
        actor(1).load_weights_blob(ckpt.encode_blob(payload, 3))


def test_blob_obs_layout_mismatch():
    info2 = dict(INFO, obs_shape=8)
    other = Actor(IVDACConfig(), info2)
    with pytest.raises(WeightBlobError, match="obs_dim"):
        actor(0).load_weights_blob(other.weights_blob())
