"""The ROS 2 topic contract: names, array layouts and numpy <-> message codecs (no rclpy).

Every node imports its names and codecs from here and its QoS profiles from
:mod:`ivrl_ros.nodes.qos`, so the contract lives in one place (documented for users in
``docs/topics.md``) and code that only packs or unpacks records (the episode assembler) loads no
ROS client library. Standard message types only:

- per-step records are 1-D ``Float32MultiArray`` / ``Int32MultiArray`` whose single layout
  dimension is labelled with the record's segments, e.g. ``"episode,step,final,obs:31,avail:11"``;
  integers in float records (episode, step, flags) are exact below 2**24;
- every per-step record starts with ``(episode, step)`` so the trainer joins records exactly;
- weight blobs and ONNX policy blobs are ``UInt8MultiArray`` (the learning core's frame: magic,
  format, version, sha256, optional HMAC; ``ivrl_ros.learning.deploy.blobs``);
- episode events and training metrics are ``std_msgs/String`` holding one JSON object.

Decoders raise :class:`ContractError` with a specific message; nodes log it and publish nothing.
Arrays are filled through ``array.array`` (``frombytes``), ~100x faster than from numpy directly.
"""

from __future__ import annotations

import array
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from std_msgs.msg import (
    Float32MultiArray,
    Int32MultiArray,
    MultiArrayDimension,
    UInt8MultiArray,
)

# the JSON messages (episode events, arena info, actor spec, metrics, /recorder/ready), their
# signatures and the ContractError every decoder raises
from ivrl_ros.nodes.json_contract import (  # noqa: F401 (re-exported: the contract's one place)
    EPISODE_EVENTS,
    FLOAT_INT_LIMIT,
    HMAC_FIELD,
    MAX_JSON_CHARS,
    MAX_JSON_DEPTH,
    ContractError,
    decode_episode_event,
    decode_json,
    decode_recorder_ready,
    encode_json,
    encode_recorder_ready,
    json_depth,
    sign_json,
    verify_json,
)

# ---------------------------------------------------------------------------------------------
# Names. Robot topics are relative (resolved under the node namespace, e.g. /ugv_0/obs).
# ---------------------------------------------------------------------------------------------
OBS = "obs"  # arena -> agent, trainer   Float32MultiArray  [episode, step, final, obs, avail]
ACTION = (
    "action"  # agent -> arena, trainer   Int32MultiArray    [episode, step, action, policy_version]
)
NEEDS = "needs"  # agent -> trainer          Float32MultiArray  [episode, step, policy_version, w]
CMD_VEL = "cmd_vel"  # agent -> (robot base)     geometry_msgs/Twist
UTILITY = "utility"  # arena -> trainer          Float32MultiArray  [episode, step, u]
ODOM = "odom"  # arena -> (viz)            nav_msgs/Odometry

ARENA_INFO = "/arena/info"  # String JSON, latched: scenario, env_info, mode, seed
ARENA_STATE = "/arena/state"  # Float32MultiArray [episode, step, final, state]
ARENA_STEP = "/arena/step"  # Float32MultiArray step result, see STEP_FIELDS
ARENA_EPISODE = "/arena/episode"  # String JSON episode events (start / end)
ARENA_MARKERS = "/arena/markers"  # visualization_msgs/MarkerArray
CLOCK = "/clock"  # rosgraph_msgs/Clock (sim time)
TRAINER_WEIGHTS = "/trainer/weights"  # UInt8MultiArray weight blob, latched
TRAINER_METRICS = "/trainer/metrics"  # String JSON per update
TRAINER_ACTOR_SPEC = "/trainer/actor_spec"  # String JSON, latched: algo, env_info, needs_preset
TRAINER_POLICY_ONNX = "/trainer/policy_onnx"  # UInt8MultiArray ONNX policy blob, latched
RECORDER_READY = "/recorder/ready"  # String JSON, latched: ivrl_record reads every team topic

MODES = ("lockstep", "free")

#: scalar fields of /arena/step after the (episode, step) header, then `actions:n`, `fallback:n`.
#: ``done``: the episode is over, for any reason; ``episode_limit``: it was the time limit (the
#: learner's ``Batch.terminated`` is ``done and not episode_limit``).
STEP_FIELDS = ("reward", "done", "battle_won", "episode_limit", "enemies_killed", "allies_dead")

INT32_MAX = 2**31 - 1
#: |x| bound of every float value a node accepts (observations, state, utilities, rewards):
#: finite float32 values near 3.4e38 overflow the networks to inf/NaN
VALUE_BOUND = 1e6


def robot_topic(robot: str, name: str, world: str = "") -> str:
    """Absolute name of a robot's topic, e.g. ``robot_topic('ugv_0', OBS) == '/ugv_0/obs'``;
    in arena world ``'/arena_1'``: ``'/arena_1/ugv_0/obs'``."""
    return f"{world}/{robot}/{name}"


# Several arenas on one graph: each arena_node runs in its own namespace, its *world* (e.g.
# /arena_0), with its robots' agent_nodes below it (/arena_0/ugv_0). Every arena and robot topic
# then carries the world as a prefix (/arena_0/arena/step, /arena_0/ugv_0/obs, /arena_0/clock);
# the trainer's topics stay shared (/trainer/...). The world '' is the one-arena layout above.
def world_topic(world: str, name: str) -> str:
    """An arena topic of world ``world``: ``world_topic('/arena_0', ARENA_STEP) ==
    '/arena_0/arena/step'``; ``world_topic('', ARENA_STEP) == ARENA_STEP``."""
    return f"{world}{name}"


def check_world(world: str) -> str:
    """A world name as topics use it: '' (the root) or '/a[/b...]' without a trailing '/'
    (a node namespace, e.g. '/arena_0'). Raises ValueError for anything else."""
    w = "/" + world.strip("/") if world.strip("/") else ""
    if w and not all(
        part
        and (part[0].isalpha() or part[0] == "_")
        and all(c.isalnum() or c == "_" for c in part)
        for part in w[1:].split("/")
    ):
        raise ValueError(
            f"world {world!r} is not a ROS namespace (letters, digits, '_' "
            "between '/', not starting with a digit)"
        )
    return w


def parse_worlds(text: str) -> list[str]:
    """Space-separated worlds ('/arena_0 /arena_1') as world names; empty text is the one arena
    at the root (['']). Raises ValueError for a bad name, a repeat, or the root beside others."""
    worlds = [check_world(w) for w in text.split()] or [""]
    if len(set(worlds)) != len(worlds) or ("" in worlds and len(worlds) > 1):
        raise ValueError(f"{text!r}: each arena once, and the root ('') only as the one arena")
    return worlds


def split_robot_namespace(namespace: str) -> tuple[str, str]:
    """An agent's node namespace -> (world, robot): '/arena_0/ugv_0' -> ('/arena_0', 'ugv_0'),
    '/ugv_0' -> ('', 'ugv_0')."""
    parts = namespace.strip("/").split("/")
    return check_world("/".join(parts[:-1])), parts[-1]


# ---------------------------------------------------------------------------------------------
# Codecs
# ---------------------------------------------------------------------------------------------
def _layout_f32(msg, label: str, size: int) -> None:
    msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=size)]
    msg.layout.data_offset = 0


def pack_f32(label: str, header: Sequence[float], *parts: np.ndarray) -> Float32MultiArray:
    """A labelled 1-D Float32MultiArray: ``header`` scalars then each part flattened."""
    flat = np.concatenate(
        [np.asarray(header, np.float32)] + [np.asarray(p, np.float32).ravel() for p in parts]
    )
    data = array.array("f")
    data.frombytes(flat.tobytes())
    msg = Float32MultiArray()
    _layout_f32(msg, label, len(data))
    msg.data = data
    return msg


def pack_i32(label: str, values: Sequence[int]) -> Int32MultiArray:
    """A labelled 1-D Int32MultiArray of ``values`` (ContractError outside int32)."""
    msg = Int32MultiArray()
    ints = [int(v) for v in values]
    if any(not -INT32_MAX - 1 <= v <= INT32_MAX for v in ints):
        raise ContractError(f"{label}: values {ints} do not fit int32")
    data = array.array("i", ints)
    _layout_f32(msg, label, len(data))
    msg.data = data
    return msg


def _f32(msg: Float32MultiArray, expected: int, what: str) -> np.ndarray:
    data = (
        np.frombuffer(msg.data, np.float32)
        if isinstance(msg.data, array.array)
        else np.asarray(msg.data, np.float32)
    )
    if data.size != expected:
        raise ContractError(f"{what}: expected {expected} floats, got {data.size}")
    return data


def _header(data: np.ndarray, n: int, what: str) -> tuple[int, ...]:
    head = data[:n].tolist()  # plain floats: a few scalar checks, no numpy overhead
    for v in head:
        if not 0 <= v < FLOAT_INT_LIMIT or v != int(v):  # also false for NaN / inf
            raise ContractError(f"{what}: header {head} must be non-negative integers")
    return tuple(int(v) for v in head)


def _finite(x: np.ndarray, what: str) -> np.ndarray:
    """``x`` if every value is finite and within +-VALUE_BOUND, else ContractError."""
    if not x.size:
        return x
    lo, hi = float(x.min()), float(x.max())  # NaN propagates into both
    if -VALUE_BOUND <= lo and hi <= VALUE_BOUND:
        return x
    if not np.isfinite(x).all():
        bad = np.flatnonzero(~np.isfinite(x))
        raise ContractError(f"{what}: non-finite values (NaN/inf) at indices {bad[:8].tolist()}")
    bad = np.flatnonzero(np.abs(x) > VALUE_BOUND)
    raise ContractError(f"{what}: values beyond +-{VALUE_BOUND:g} at indices {bad[:8].tolist()}")


@dataclass(frozen=True)
class ObsRecord:
    """A robot's local observation and available-action mask for one (episode, step).

    ``final`` marks the terminal observation (after the last step): the trainer keeps it for
    bootstrapping, agents do not act on it.
    """

    episode: int
    step: int
    final: bool
    obs: np.ndarray  # float32 (obs_dim,)
    avail: np.ndarray  # int8 (n_actions,)


def obs_label(obs_dim: int, n_actions: int) -> str:
    """Layout label of an observation record."""
    return f"episode,step,final,obs:{obs_dim},avail:{n_actions}"


def encode_obs(
    episode: int, step: int, final: bool, obs: np.ndarray, avail: np.ndarray
) -> Float32MultiArray:
    """``<robot>/obs``: ``[episode, step, final, obs, avail]``."""
    return pack_f32(obs_label(obs.size, avail.size), (episode, step, float(final)), obs, avail)


def decode_obs(msg: Float32MultiArray, obs_dim: int, n_actions: int) -> ObsRecord:
    """Check and unpack ``<robot>/obs``; raises :class:`ContractError`."""
    data = _f32(msg, 3 + obs_dim + n_actions, "observation")
    episode, step, final = _header(data, 3, "observation")
    if final not in (0, 1):
        raise ContractError(f"observation: final flag must be 0 or 1, got {final}")
    obs = _finite(data[3 : 3 + obs_dim], f"observation (episode {episode}, step {step})")
    avail_f = data[3 + obs_dim :]
    avail = (
        avail_f.astype(np.int8) if np.isfinite(avail_f.sum()) else np.full(n_actions, 2, np.int8)
    )
    if avail.min() < 0 or avail.max() > 1 or not np.array_equal(avail, avail_f):
        raise ContractError(f"observation (episode {episode}, step {step}): avail mask must be 0/1")
    if not final and not avail.any():
        raise ContractError(f"observation (episode {episode}, step {step}): no available action")
    return ObsRecord(episode, step, bool(final), obs, avail)


@dataclass(frozen=True)
class ActionRecord:
    """A robot's action for one (episode, step) and the policy version that chose it."""

    episode: int
    step: int
    action: int
    policy_version: int


ACTION_LABEL = "episode,step,action,policy_version"


def encode_action(episode: int, step: int, action: int, policy_version: int) -> Int32MultiArray:
    """``<robot>/action``: ``[episode, step, action, policy_version]``."""
    return pack_i32(ACTION_LABEL, (episode, step, action, policy_version))


def decode_action(msg: Int32MultiArray) -> ActionRecord:
    """Check and unpack ``<robot>/action``; raises :class:`ContractError`."""
    data = list(msg.data)
    if len(data) != 4:
        raise ContractError(
            f"action: expected 4 ints [episode, step, action, policy_version], got {len(data)}"
        )
    if min(data[0], data[1], data[3]) < 0:
        raise ContractError(f"action: negative episode/step/version in {data}")
    if max(data[0], data[1], data[3]) >= FLOAT_INT_LIMIT:
        raise ContractError(f"action: episode/step/version in {data} beyond {FLOAT_INT_LIMIT - 1}")
    return ActionRecord(*(int(v) for v in data))


@dataclass(frozen=True)
class VectorRecord:
    """``[episode, step, (version,) values]``: needs weights, utilities, global state."""

    episode: int
    step: int
    values: np.ndarray
    extra: int = 0  # needs: policy_version; state: final flag
    behaviour_logp: float = 0.0  # needs: log-probability of the action under the acting policy


def needs_label(n_needs: int) -> str:
    """Layout label of a needs-weights record."""
    return f"episode,step,policy_version,behaviour_logp,needs_w:{n_needs}"


def encode_needs(
    episode: int, step: int, version: int, w: np.ndarray, behaviour_logp: float = 0.0
) -> Float32MultiArray:
    """``<robot>/needs``: ``[episode, step, policy_version, behaviour_logp, w]`` (the
    log-probability of the action the robot took under the policy that chose it, for V-trace)."""
    return pack_f32(needs_label(w.size), (episode, step, version, behaviour_logp), w)


def decode_needs(msg: Float32MultiArray, n_needs: int) -> VectorRecord:
    """Check and unpack ``<robot>/needs`` (``extra`` = policy version)."""
    data = _f32(msg, 4 + n_needs, "needs")
    episode, step, version = _header(data, 3, "needs")
    logp = float(data[3])
    if not np.isfinite(logp) or logp > 1e-4:
        raise ContractError(
            f"needs (episode {episode}, step {step}): behaviour_logp must be a "
            f"finite log-probability (<= 0), got {logp}"
        )
    w = _finite(data[4:], "needs")
    if w.min(initial=0.0) < 0 or abs(float(w.sum(dtype=np.float64)) - 1.0) > 1e-3:
        raise ContractError(
            f"needs (episode {episode}, step {step}): weights must be "
            f"non-negative and sum to 1, got {w.tolist()}"
        )
    return VectorRecord(episode, step, w, version, min(logp, 0.0))


def encode_utility(episode: int, step: int, u: np.ndarray) -> Float32MultiArray:
    """``<robot>/utility``: ``[episode, step, u]``."""
    return pack_f32(f"episode,step,utility:{u.size}", (episode, step), u)


def decode_utility(msg: Float32MultiArray, n_needs: int) -> VectorRecord:
    """Check and unpack ``<robot>/utility``."""
    data = _f32(msg, 2 + n_needs, "utility")
    episode, step = _header(data, 2, "utility")
    return VectorRecord(episode, step, _finite(data[2:], "utility"))


def encode_state(episode: int, step: int, final: bool, state: np.ndarray) -> Float32MultiArray:
    """``/arena/state``: ``[episode, step, final, state]``."""
    return pack_f32(f"episode,step,final,state:{state.size}", (episode, step, float(final)), state)


def decode_state(msg: Float32MultiArray, state_dim: int) -> VectorRecord:
    """Check and unpack ``/arena/state`` (``extra`` = final flag)."""
    data = _f32(msg, 3 + state_dim, "state")
    episode, step, final = _header(data, 3, "state")
    return VectorRecord(episode, step, _finite(data[3:], "state"), final)


@dataclass(frozen=True)
class StepRecord:
    """The arena's result of stepping (episode, step): what was applied and what came of it.

    ``done`` is true on the last step of an episode whatever ended it; ``episode_limit`` says
    whether that was the time limit (a truncation, not a terminal outcome).
    """

    episode: int
    step: int
    reward: float
    done: bool
    battle_won: bool
    episode_limit: bool
    enemies_killed: int
    allies_dead: int
    actions: np.ndarray  # int64 (n_agents,) the actions the arena applied
    fallback: np.ndarray  # bool (n_agents,) True where the arena used its fallback action


def step_label(n_agents: int) -> str:
    """Layout label of ``/arena/step`` (segments: header, :data:`STEP_FIELDS`, actions, fallback)."""
    return "episode,step," + ",".join(STEP_FIELDS) + f",actions:{n_agents},fallback:{n_agents}"


def encode_step(r: StepRecord) -> Float32MultiArray:
    """``/arena/step`` from a :class:`StepRecord`."""
    head = (
        r.episode,
        r.step,
        r.reward,
        float(r.done),
        float(r.battle_won),
        float(r.episode_limit),
        r.enemies_killed,
        r.allies_dead,
    )
    return pack_f32(step_label(r.actions.size), head, r.actions, r.fallback)


def decode_step(msg: Float32MultiArray, n_agents: int) -> StepRecord:
    """Check and unpack ``/arena/step``; raises :class:`ContractError`."""
    nf = len(STEP_FIELDS)
    data = _f32(msg, 2 + nf + 2 * n_agents, "step result")
    episode, step = _header(data, 2, "step result")
    f = _finite(data[2 : 2 + nf], "step result")
    acts = data[2 + nf : 2 + nf + n_agents]
    return StepRecord(
        episode,
        step,
        float(f[0]),
        bool(f[1]),
        bool(f[2]),
        bool(f[3]),
        int(f[4]),
        int(f[5]),
        acts.astype(np.int64),
        data[2 + nf + n_agents :] != 0,
    )


def encode_blob(blob: bytes, policy_version: int, label: str = "weights_blob") -> UInt8MultiArray:
    """``/trainer/weights`` (``/trainer/policy_onnx`` with label ``onnx_blob``): the learning
    core's weight (ONNX policy) blob as bytes, labelled with its version."""
    msg = UInt8MultiArray()
    data = array.array("B")
    data.frombytes(blob)
    msg.layout.dim = [
        MultiArrayDimension(
            label=f"{label},policy_version:{policy_version}", size=len(data), stride=len(data)
        )
    ]
    msg.data = data
    return msg


def decode_blob(msg: UInt8MultiArray, max_bytes: int | None = None) -> bytes:
    """The weight blob's bytes (checked by the learning core when loaded). Raises
    :class:`ContractError` above ``max_bytes`` before copying anything."""
    data = msg.data
    if max_bytes is not None and len(data) > max_bytes:
        raise ContractError(
            f"weight blob of {len(data)} bytes exceeds the cap of {max_bytes} bytes"
        )
    return data.tobytes() if isinstance(data, array.array) else bytes(data)
