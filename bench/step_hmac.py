"""What an HMAC on every per-step message would cost (for ``bench/ros_latency.py``).

The per-step topics (obs, action, needs, utility, state, step) are not signed; this is the
measurement behind that decision. A signed record here is the record with HMAC-SHA256 of its
data bytes appended to its array (8 float32 / int32 words = 32 bytes): what a sender would add
and a reader would check, travelling in the same standard message.
"""

from __future__ import annotations

import array
import hashlib
import hmac
import time

import numpy as np
from std_msgs.msg import Float32MultiArray, Int32MultiArray

from ivrl_ros.nodes import contract as tc

KEY = b"bench-step-hmac-key-0123456789abcdef"
MAC_WORDS = 8  # 32 bytes as 4-byte array items


def sign(msg, key: bytes = KEY):
    """``msg`` (a Float32 / Int32 MultiArray) with the HMAC of its data appended."""
    data = msg.data if isinstance(msg.data, array.array) else array.array("f", msg.data)
    mac = hmac.new(key, data.tobytes(), hashlib.sha256).digest()
    data.frombytes(mac)
    msg.data = data
    return msg


def verify(msg, key: bytes = KEY):
    """``msg`` without its MAC if the MAC is right; raises ContractError otherwise."""
    data = msg.data  # array.array, as rclpy delivers and the contract's encoders fill it
    raw = data.tobytes()
    body, mac = raw[: -4 * MAC_WORDS], raw[-4 * MAC_WORDS :]
    if not hmac.compare_digest(hmac.new(key, body, hashlib.sha256).digest(), mac):
        raise tc.ContractError("per-step record: signature mismatch")
    out = array.array(data.typecode)
    out.frombytes(body)
    msg.data = out
    return msg


def _per_call_us(fn, n: int) -> float:
    for _ in range(min(n, 200)):  # warm-up
        fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def codec_costs(obs: np.ndarray, avail: np.ndarray, n: int = 5000) -> dict[str, tuple]:
    """Per-message microseconds, in this process: ``{record: (encode, encode + sign,
    decode, verify + decode)}`` for the largest (obs) and smallest (action) per-step record."""
    d, A = obs.size, avail.size
    enc_obs = lambda: tc.encode_obs(1, 2, False, obs, avail)
    enc_act = lambda: tc.encode_action(1, 2, 3, 4)
    signed_obs, signed_act = sign(enc_obs()), sign(enc_act())
    plain_obs, plain_act = enc_obs(), enc_act()

    def verify_decode_obs():
        m = Float32MultiArray(data=array.array("f", signed_obs.data))
        tc.decode_obs(verify(m), d, A)

    def verify_decode_act():
        m = Int32MultiArray(data=array.array("i", signed_act.data))
        tc.decode_action(verify(m))

    def copy_decode_obs():  # the same copy as above, without the MAC: a fair baseline
        tc.decode_obs(Float32MultiArray(data=array.array("f", plain_obs.data)), d, A)

    def copy_decode_act():
        tc.decode_action(Int32MultiArray(data=array.array("i", plain_act.data)))

    return {
        "obs": (
            _per_call_us(enc_obs, n),
            _per_call_us(lambda: sign(enc_obs()), n),
            _per_call_us(copy_decode_obs, n),
            _per_call_us(verify_decode_obs, n),
        ),
        "action": (
            _per_call_us(enc_act, n),
            _per_call_us(lambda: sign(enc_act()), n),
            _per_call_us(copy_decode_act, n),
            _per_call_us(verify_decode_act, n),
        ),
    }


def messages_per_step(n_agents: int) -> tuple[int, int]:
    """(signatures, verifications) per lockstep step if every per-step record were signed:
    obs, utility, action and needs per robot plus state and step; obs is read by the agent
    and the trainer, action by the arena and the trainer, the rest by the trainer."""
    return 4 * n_agents + 2, 6 * n_agents + 2
