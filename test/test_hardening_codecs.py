"""Hardening (issue 9) without ROS processes: value bounds, int32 ids and versions, policy
output checks, the weight blob's header digest, size cap and HMAC, signed actor specs."""

from __future__ import annotations

import hashlib
import struct

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ivrl_ros.learning import checkpoint as ckpt
from ivrl_ros.learning.acting import PolicyOutputError, check_outputs
from ivrl_ros.learning.deploy import blobs
from ivrl_ros.learning.training_state import actor_spec, new_actor
from ivrl_ros.nodes import contract as tc

SCENARIO = "heterogeneous_melee"
KEY = b"k" * 32


@pytest.fixture(scope="module")
def actor():
    return new_actor(SCENARIO, seed=0, version=5)


def _obs(actor, x):
    obs = np.zeros(actor.obs_dim, np.float32)
    obs[2] = x
    return tc.encode_obs(0, 1, False, obs, np.ones(actor.n_actions, np.float32))


# -- finding 1: huge finite observations and weights ------------------------------------------
@pytest.mark.parametrize("x", [3.4e38, -3.4e38, 1.0000001e6])
def test_huge_finite_observation_is_a_specific_contract_error(actor, x):
    with pytest.raises(tc.ContractError, match=r"values beyond \+-1e\+06 at indices \[2\]"):
        tc.decode_obs(_obs(actor, x), actor.obs_dim, actor.n_actions)
    assert tc.decode_obs(_obs(actor, 1e6), actor.obs_dim, actor.n_actions).obs[2] == 1e6


def test_huge_values_in_trainer_records_are_rejected():
    with pytest.raises(tc.ContractError, match="beyond"):
        tc.decode_utility(tc.encode_utility(0, 0, np.array([0, 3e38, 0, 0], np.float32)), 4)
    with pytest.raises(tc.ContractError, match="beyond"):
        tc.decode_state(tc.encode_state(0, 0, False, np.full(3, -1e30, np.float32)), 3)
    with pytest.raises(tc.ContractError, match="sum to 1"):
        tc.decode_needs(tc.encode_needs(0, 0, 1, np.array([0.5, 0.5, 0.5, 0.5], np.float32)), 4)


def test_needs_records_carry_the_behaviour_log_probability():
    w = np.array([0.25, 0.25, 0.25, 0.25], np.float32)
    rec = tc.decode_needs(tc.encode_needs(3, 7, 2, w, -1.25), 4)
    assert (rec.episode, rec.step, rec.extra, rec.behaviour_logp) == (3, 7, 2, -1.25)
    for bad in (0.5, float("nan"), float("inf")):
        with pytest.raises(
            tc.ContractError, match="behaviour_logp must be a finite log-probability"
        ):
            tc.decode_needs(tc.encode_needs(3, 7, 2, w, bad), 4)


def _blown_up(actor, factor):
    big = new_actor(SCENARIO, seed=0, version=6)
    big.load_state_dict(
        {k: v * factor if v.is_floating_point() else v for k, v in actor.state_dict().items()}
    )
    return big


def test_policy_outputs_from_huge_weights_are_caught_not_sampled(actor):
    """Before: torch.multinomial raised an opaque RuntimeError (the agent died) and a greedy
    agent published NaN needs weights."""
    big = _blown_up(actor, 1e30)
    obs = torch.full((1, actor.obs_dim), 1e6)
    avail = torch.ones(1, actor.n_actions)
    ids = torch.tensor([0])
    with pytest.raises(PolicyOutputError):
        big.act_torch(obs, avail, ids, big.initial_hidden(1), greedy=False)
    a, w, _ = big.act_torch(obs, avail, ids, big.initial_hidden(1), greedy=True)
    with pytest.raises(PolicyOutputError):
        check_outputs(a, w, avail)
    with pytest.raises(PolicyOutputError):  # the checked API raises the same
        big.act(obs.numpy(), avail.numpy(), [0], greedy=True)


def test_check_outputs_rejects_unavailable_actions_and_off_simplex_needs():
    avail = torch.tensor([[0.0, 1.0, 0.0]])
    check_outputs(torch.tensor([1]), torch.tensor([[0.25, 0.75]]), avail)
    for a, w in (
        (torch.tensor([0]), torch.tensor([[0.5, 0.5]])),
        (torch.tensor([7]), torch.tensor([[0.5, 0.5]])),
        (torch.tensor([1]), torch.tensor([[0.9, 0.9]])),
        (torch.tensor([1]), torch.tensor([[float("nan"), 0.5]])),
    ):
        with pytest.raises(PolicyOutputError):
            check_outputs(a, w, avail)


def test_blob_with_huge_weights_is_rejected(actor):
    target = new_actor(SCENARIO, seed=1, version=0)
    with pytest.raises(ckpt.WeightBlobError, match="beyond"):
        target.load_weights_blob(_blown_up(actor, 1e30).weights_blob())
    assert target.version == 0


# -- findings 2 and 3: versions in range, header inside the digest ----------------------------
def _forge(blob: bytes, version: int) -> bytes:
    """``blob`` relabelled with ``version`` and a *recomputed* sha256 (what anyone can do)."""
    magic, fmt, flags, _, length, _, mac = struct.unpack_from(">8sHHQQ32s32s", blob)
    body = blob[ckpt.HEADER_SIZE :]
    covered = struct.pack(">8sHHQQ", magic, fmt, flags, version, length) + body
    return (
        struct.pack(
            ">8sHHQQ32s32s",
            magic,
            fmt,
            flags,
            version,
            length,
            hashlib.sha256(covered).digest(),
            mac,
        )
        + body
    )


@pytest.mark.parametrize("version", [2**31, 2**31 - 1, 2**24, 2**64 - 1])
def test_blob_version_beyond_the_contract_is_rejected(actor, version):
    with pytest.raises(ckpt.WeightBlobError, match="out of range"):
        new_actor(SCENARIO, version=0).load_weights_blob(_forge(actor.weights_blob(), version))
    assert ckpt.decode_blob(_forge(actor.weights_blob(), ckpt.MAX_VERSION))[0] == ckpt.MAX_VERSION
    with pytest.raises(ckpt.WeightBlobError, match="out of range"):
        ckpt.encode_blob({}, version)


def test_unsigned_blob_with_a_mac_or_unknown_flags_is_malformed(actor):
    blob = bytearray(actor.weights_blob())
    blob[ckpt.HEADER_SIZE - 1] ^= 1  # last byte of the (unchecked, unkeyed) hmac field
    with pytest.raises(ckpt.WeightBlobError, match="inconsistent"):
        ckpt.decode_blob(bytes(blob))
    flags = bytearray(actor.weights_blob())
    flags[11] |= 4
    with pytest.raises(ckpt.WeightBlobError, match="checksum|inconsistent"):
        ckpt.decode_blob(bytes(flags))


def test_relabelled_version_is_a_checksum_mismatch(actor):
    blob = bytearray(actor.weights_blob())
    struct.pack_into(">Q", blob, 12, 100)  # version field, sha256 left as it was
    with pytest.raises(ckpt.WeightBlobError, match="checksum mismatch"):
        ckpt.decode_blob(bytes(blob))


def test_action_codec_keeps_ids_within_the_contract():
    with pytest.raises(tc.ContractError, match="int32"):
        tc.encode_action(0, 1, 2, 2**31)  # was an OverflowError out of array.array
    with pytest.raises(tc.ContractError, match="beyond"):
        tc.decode_action(tc.pack_i32(tc.ACTION_LABEL, (0, 1, 2, 2**31 - 1)))


# -- finding 5: size cap ----------------------------------------------------------------------
def test_blob_over_the_size_cap_is_refused_before_copying(actor):
    big = tc.encode_blob(actor.weights_blob(), 5)
    assert tc.decode_blob(big, blobs.MAX_FRAME_BYTES)
    with pytest.raises(tc.ContractError, match="exceeds the cap"):
        tc.decode_blob(big, 1000)
    with pytest.raises(ckpt.WeightBlobError, match="exceeds the cap"):
        ckpt.decode_blob(b"\0" * (blobs.MAX_FRAME_BYTES + 1))


# -- finding 7: HMAC over the blob and the actor spec -----------------------------------------
def test_signed_blobs_and_keyed_loading(actor):
    target = new_actor(SCENARIO, seed=1, version=0)
    signed = actor.weights_blob(KEY)
    assert target.load_weights_blob(signed, KEY) == 5
    assert target.load_weights_blob(signed) == 5  # no key: integrity only
    with pytest.raises(ckpt.WeightBlobError, match="unsigned"):
        target.load_weights_blob(actor.weights_blob(), KEY)
    with pytest.raises(ckpt.WeightBlobError, match="signature mismatch"):
        target.load_weights_blob(actor.weights_blob(b"x" * 32), KEY)
    with pytest.raises(ckpt.WeightBlobError, match="signature mismatch"):
        target.load_weights_blob(_forge(signed, 6), KEY)  # relabel + recomputed sha256


def test_signed_actor_spec(actor):
    spec = tc.sign_json(actor_spec(actor), KEY)
    assert tc.verify_json(tc.decode_json(tc.encode_json(spec), "spec"), KEY, "spec") == spec
    with pytest.raises(tc.ContractError, match="unsigned"):
        tc.verify_json(actor_spec(actor), KEY, "actor spec")
    with pytest.raises(tc.ContractError, match="signature mismatch"):
        tc.verify_json({**spec, "needs_preset": [1, 0, 0, 0]}, KEY, "actor spec")


def test_key_file(tmp_path):
    (tmp_path / "k").write_bytes(b"  " + KEY + b"\n")
    assert ckpt.load_key(tmp_path / "k") == KEY
    (tmp_path / "short").write_bytes(b"abc")
    with pytest.raises(ckpt.WeightBlobError, match="need >= 16"):
        ckpt.load_key(tmp_path / "short")
    with pytest.raises(ckpt.WeightBlobError, match="No such file"):
        ckpt.load_key(tmp_path / "missing")


# -- JSON topics: size and nesting bounded before parsing ---------------------------------------
DEEP = "[" * 100_000 + "]" * 100_000


@pytest.mark.parametrize(
    "decode",
    [
        lambda m: tc.decode_json(m, "arena info"),
        lambda m: tc.decode_json(m, "actor spec"),
        tc.decode_episode_event,
        tc.decode_recorder_ready,
    ],
    ids=["arena_info", "actor_spec", "episode_event", "recorder_ready"],
)
@pytest.mark.parametrize("text", [DEEP, '{"a": ' + DEEP + "}", "[" * 100_000])
def test_a_deeply_nested_json_message_is_a_specific_error(decode, text):
    from std_msgs.msg import String

    # before: RecursionError inside json.loads, caught only by the callback guard
    with pytest.raises(
        tc.ContractError, match=r"JSON nested 10000[01] deep exceeds the limit of 32"
    ):
        decode(String(data=text))


def test_an_oversized_json_message_is_refused_before_parsing():
    from std_msgs.msg import String

    text = '{"a": "' + "x" * tc.MAX_JSON_CHARS + '"}'
    with pytest.raises(tc.ContractError, match=r"JSON of \d+ characters exceeds the limit"):
        tc.decode_json(String(data=text), "arena info")


def test_brackets_inside_strings_do_not_count_as_nesting():
    from std_msgs.msg import String

    obj = {"a": "[" * 1000 + '\\"{' * 50, "b": [[1, {"c": "]]]"}]]}
    assert tc.decode_json(String(data=__import__("json").dumps(obj)), "x") == obj


def _depth(o) -> int:
    if isinstance(o, dict):
        return 1 + max(map(_depth, o.values()), default=0)
    if isinstance(o, list):
        return 1 + max(map(_depth, o), default=0)
    return 0


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.text(alphabet='[]{}"\\ab', max_size=6),
    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=4), c, max_size=3),
    max_leaves=30,
)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(obj=json_values)
def test_json_depth_is_the_real_nesting(obj):
    import json

    assert tc.json_depth(json.dumps(obj)) == _depth(obj)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(text=st.text(alphabet='[]{}":,\\ 1a', max_size=300))
def test_any_text_is_json_or_a_contract_error(text):
    from std_msgs.msg import String

    try:
        tc.decode_json(String(data=text), "x")
    except tc.ContractError:
        pass  # never RecursionError or any other exception


def test_episode_events_are_checked_and_signed_ones_verified():
    from std_msgs.msg import String

    ev = {"event": "start", "episode": 7, "seed": 1}
    assert tc.decode_episode_event(tc.encode_json(ev))["episode"] == 7
    signed = tc.encode_json(tc.sign_json(ev, KEY))
    assert tc.decode_episode_event(signed, KEY)["episode"] == 7
    with pytest.raises(tc.ContractError, match="episode event: unsigned"):
        tc.decode_episode_event(tc.encode_json(ev), KEY)
    with pytest.raises(tc.ContractError, match="signature mismatch"):
        tc.decode_episode_event(tc.encode_json(tc.sign_json(ev, b"o" * 32)), KEY)
    for bad, text in (
        ({"event": "start", "episode": 2**24}, "is not an integer in 0..16777215"),
        ({"event": "start", "episode": True}, "is not an integer"),
        ({"event": "begin", "episode": 1}, "is not 'start' or 'end'"),
    ):
        with pytest.raises(tc.ContractError, match=text):
            tc.decode_episode_event(String(data=__import__("json").dumps(bad)))
