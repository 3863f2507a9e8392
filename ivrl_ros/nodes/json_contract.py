"""The topic contract's JSON messages: one bounded decoder for every JSON topic
(``/arena/episode``, ``/arena/info``, ``/trainer/actor_spec``, ``/trainer/metrics``,
``/recorder/ready``) and HMAC-signed JSON. Re-exported by :mod:`ivrl_ros.nodes.contract`."""

from __future__ import annotations

import hashlib
import hmac
import json
import re
import time
from collections.abc import Sequence

import numpy as np
from std_msgs.msg import String

FLOAT_INT_LIMIT = 2**24  # integers stored in float32 records are exact below this


class ContractError(ValueError):
    """A message does not follow the topic contract (wrong length, NaN, bad header, ...)."""


def encode_json(obj: dict) -> String:
    """A ``std_msgs/String`` holding ``obj`` as compact JSON."""
    return String(data=json.dumps(obj, separators=(",", ":")))


#: bounds of every JSON message a node reads, checked before the text is parsed: the largest
#: real one (an actor spec, ~2 kB, nested 3 deep) is far below both, while a 100,000-deep array
#: would make the recursive decoder raise RecursionError
MAX_JSON_CHARS = 1 << 20
MAX_JSON_DEPTH = 32
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_OPEN, _CLOSE = np.frombuffer(b"[{", np.uint8), np.frombuffer(b"]}", np.uint8)


def json_depth(text: str) -> int:
    """Deepest bracket nesting of JSON ``text`` (strings skipped), in one vectorised pass."""
    raw = np.frombuffer(_JSON_STRING.sub("", text).encode(), np.uint8)
    if not raw.size:
        return 0
    step = np.isin(raw, _OPEN).astype(np.int32) - np.isin(raw, _CLOSE)
    return int(np.cumsum(step).max(initial=0))


def decode_json(msg: String, what: str) -> dict:
    """The JSON object in ``msg``; raises :class:`ContractError` if it is not one, or if it is
    longer than :data:`MAX_JSON_CHARS` or nested deeper than :data:`MAX_JSON_DEPTH` (both
    checked before parsing, so no input reaches the decoder's recursion limit)."""
    text = msg.data
    if len(text) > MAX_JSON_CHARS:
        raise ContractError(
            f"{what}: JSON of {len(text)} characters exceeds the limit of {MAX_JSON_CHARS}"
        )
    depth = json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise ContractError(
            f"{what}: JSON nested {depth} deep exceeds the limit of {MAX_JSON_DEPTH}"
        )
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        raise ContractError(f"{what}: not JSON ({e})") from None
    if not isinstance(obj, dict):
        raise ContractError(f"{what}: expected a JSON object, got {type(obj).__name__}")
    return obj


EPISODE_EVENTS = ("start", "end")


def decode_episode_event(msg: String, key: bytes | None = None) -> dict:
    """An ``/arena/episode`` event: a JSON object whose ``event`` is 'start' or 'end' and whose
    ``episode`` is an integer in 0..2^24-1; with ``key``, signed with it (:func:`verify_json`).
    Raises :class:`ContractError`."""
    ev = decode_json(msg, "episode event")
    if key is not None:
        verify_json(ev, key, "episode event")
    e = ev.get("episode")
    if ev.get("event") not in EPISODE_EVENTS:
        raise ContractError(f"episode event: event {ev.get('event')!r} is not 'start' or 'end'")
    if type(e) is not int or not 0 <= e < FLOAT_INT_LIMIT:  # (a bool is no id)
        raise ContractError(
            f"episode event: episode {e!r} is not an integer in 0..{FLOAT_INT_LIMIT - 1}"
        )
    return ev


def encode_recorder_ready(node: str, topics: Sequence[str]) -> String:
    """/recorder/ready: the recorder's fully qualified node name and the topics it waited for."""
    return encode_json({"node": node, "topics": list(topics), "time": time.time()})


def decode_recorder_ready(msg: String) -> tuple[str, list[str]]:
    """(recorder node, topics) of a /recorder/ready message; :class:`ContractError` if malformed."""
    obj = decode_json(msg, "recorder ready")
    node, topics = obj.get("node"), obj.get("topics")
    if (
        not isinstance(node, str)
        or not isinstance(topics, list)
        or not all(isinstance(t, str) for t in topics)
    ):
        raise ContractError(
            "recorder ready: expected 'node' (string) and 'topics' (list of "
            f"strings), got {sorted(obj)}"
        )
    return node, topics


# ---------------------------------------------------------------------------------------------
# Signed JSON (the actor spec): an "hmac" field, HMAC-SHA256 of the canonical JSON of the rest
# ---------------------------------------------------------------------------------------------
HMAC_FIELD = "hmac"


def _canonical(obj: dict) -> bytes:
    return json.dumps(
        {k: v for k, v in obj.items() if k != HMAC_FIELD}, sort_keys=True, separators=(",", ":")
    ).encode()


def sign_json(obj: dict, key: bytes) -> dict:
    """``obj`` with an ``hmac`` field: HMAC-SHA256 (hex) of its canonical JSON under ``key``."""
    return {**obj, HMAC_FIELD: hmac.new(key, _canonical(obj), hashlib.sha256).hexdigest()}


def verify_json(obj: dict, key: bytes, what: str) -> dict:
    """``obj`` if its ``hmac`` field is right under ``key``; else :class:`ContractError`."""
    mac = obj.get(HMAC_FIELD)
    if not isinstance(mac, str):
        raise ContractError(f"{what}: unsigned (this node requires messages signed with its key)")
    if not hmac.compare_digest(hmac.new(key, _canonical(obj), hashlib.sha256).hexdigest(), mac):
        raise ContractError(f"{what}: signature mismatch (HMAC-SHA256: another key, or tampered)")
    return obj
