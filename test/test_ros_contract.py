"""Topic contract codecs, the lockstep step gate and the episode assembler (no processes).

The assembler test feeds it the records a real arena + agents would publish, shuffled, and checks
the assembled episode against what was played.
"""

from __future__ import annotations

import array
import random
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from std_msgs.msg import Float32MultiArray, Int32MultiArray

import sim
from ivrl_ros.learning.episodes import batch_from_episodes
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes.assembler import EpisodeAssembler
from ivrl_ros.nodes.lockstep import BadAction, LateAction, StepGate

D, A = 6, 5


def test_obs_roundtrip_and_layout_label():
    obs = np.arange(D, dtype=np.float32)
    avail = np.array([0, 1, 1, 0, 1], np.int8)
    msg = tc.encode_obs(3, 7, False, obs, avail)
    assert isinstance(msg.data, array.array)
    assert msg.layout.dim[0].label == "episode,step,final,obs:6,avail:5"
    assert msg.layout.dim[0].size == 3 + D + A
    rec = tc.decode_obs(msg, D, A)
    assert (rec.episode, rec.step, rec.final) == (3, 7, False)
    np.testing.assert_array_equal(rec.obs, obs)
    np.testing.assert_array_equal(rec.avail, avail)


@pytest.mark.parametrize(
    "mutate, error",
    [
        (lambda d: d[:-1], "expected 14 floats, got 13"),
        (lambda d: d + [0.0], "expected 14 floats, got 15"),
        (lambda d: d[:4] + [float("nan")] + d[5:], "non-finite"),
        (lambda d: [-1.0] + d[1:], "non-negative integers"),
        (lambda d: [0.5] + d[1:], "non-negative integers"),
        (lambda d: d[:2] + [2.0] + d[3:], "final flag"),
        (lambda d: d[:-1] + [0.5], "avail mask must be 0/1"),
        (lambda d: d[:-A] + [0.0] * A, "no available action"),
    ],
)
def test_obs_decode_rejects_with_specific_error(mutate, error):
    good = list(tc.encode_obs(1, 2, False, np.zeros(D, np.float32), np.ones(A, np.int8)).data)
    msg = Float32MultiArray(data=mutate(good))
    with pytest.raises(tc.ContractError, match=error):
        tc.decode_obs(msg, D, A)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=20))
def test_obs_decode_fuzz_only_contract_errors(data):
    try:
        rec = tc.decode_obs(Float32MultiArray(data=data), D, A)
    except tc.ContractError:
        return
    assert np.all(np.isfinite(rec.obs)) and rec.avail.any()


def test_action_step_needs_blob_roundtrip():
    a = tc.decode_action(tc.encode_action(4, 9, 6, 12))
    assert (a.episode, a.step, a.action, a.policy_version) == (4, 9, 6, 12)
    with pytest.raises(tc.ContractError, match="expected 4 ints"):
        tc.decode_action(Int32MultiArray(data=[1, 2, 3]))
    r = tc.StepRecord(
        2, 5, 1.5, True, True, False, 3, 1, np.array([1, 2, 0]), np.array([False, True, False])
    )
    r2 = tc.decode_step(tc.encode_step(r), 3)
    assert (r2.episode, r2.step, r2.reward, r2.done, r2.battle_won, r2.enemies_killed) == (
        2,
        5,
        1.5,
        True,
        True,
        3,
    )
    np.testing.assert_array_equal(r2.actions, [1, 2, 0])
    np.testing.assert_array_equal(r2.fallback, [False, True, False])
    w = np.array([0.1, 0.2, 0.7], np.float32)
    n = tc.decode_needs(tc.encode_needs(1, 2, 3, w), 3)
    assert (n.episode, n.step, n.extra) == (1, 2, 3)
    np.testing.assert_array_equal(n.values, w)
    blob = bytes(range(256)) * 10
    assert tc.decode_blob(tc.encode_blob(blob, 7)) == blob


def test_worlds_prefix_every_arena_and_robot_topic():
    assert tc.robot_topic("ugv_0", tc.OBS) == "/ugv_0/obs"
    assert tc.robot_topic("ugv_0", tc.OBS, "/arena_1") == "/arena_1/ugv_0/obs"
    assert tc.world_topic("", tc.ARENA_STEP) == "/arena/step"
    assert tc.world_topic("/arena_0", tc.CLOCK) == "/arena_0/clock"
    assert tc.check_world("/") == "" and tc.check_world("arena_0/") == "/arena_0"
    assert tc.check_world("/site_a/arena_2") == "/site_a/arena_2"
    for bad in ("/0arena", "/arena-1", "/a//b", "/a b"):
        with pytest.raises(ValueError, match="not a ROS namespace"):
            tc.check_world(bad)
    assert tc.split_robot_namespace("/arena_0/ugv_0") == ("/arena_0", "ugv_0")
    assert tc.split_robot_namespace("/uav_3") == ("", "uav_3")


def test_qos_by_mode():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from ivrl_ros.nodes import qos

    assert qos.LATCHED_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.LATCHED_QOS.depth == 1
    assert qos.step_qos("lockstep").reliability == ReliabilityPolicy.RELIABLE
    assert qos.step_qos("free").reliability == ReliabilityPolicy.BEST_EFFORT
    with pytest.raises(ValueError):
        qos.step_qos("fast")


def test_codecs_import_no_ros_client_library():
    """The layouts and codecs load without rclpy (a fresh interpreter, so nothing is cached);
    only the QoS profiles need it."""
    code = (
        "import sys\n"
        "import ivrl_ros.nodes.contract, ivrl_ros.nodes.lockstep\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy')\n"
        "print(bad); sys.exit(bool(bad))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


def test_step_record_done_covers_time_limit_ends():
    """``done`` means the episode is over for any reason (``episode_limit`` says which); it is
    the wire label's name too."""
    assert "done" in tc.STEP_FIELDS and "terminated" not in tc.step_label(2)
    r = tc.StepRecord(0, 9, 0.0, True, False, True, 0, 0, np.zeros(2, np.int64), np.zeros(2, bool))
    r2 = tc.decode_step(tc.encode_step(r), 2)
    assert r2.done and r2.episode_limit and not r2.battle_won


# ------------------------------------------------------------------------------ step gate
def _gate(live=(True, True, True)):
    g = StepGate(3, A, timeout_s=0.5, max_age=2)
    avail = np.ones((3, A), np.int8)
    avail[:, 0] = 0
    for i, alive in enumerate(live):
        if not alive:
            avail[i] = 0
            avail[i, 0] = 1
    g.open(0, 4, np.array(live), avail, now=10.0)
    return g


def test_gate_ready_when_all_live_answered():
    g = _gate((True, False, True))
    assert not g.ready(10.1)
    g.offer(0, 0, 4, 2)
    g.offer(1, 0, 4, 0)  # the dead robot's no-op: accepted silently
    assert not g.ready(10.1)
    g.offer(2, 0, 4, 3)
    assert g.ready(10.1)
    res = g.close()
    np.testing.assert_array_equal(res.actions, [2, 0, 3])
    assert not res.fallback.any()


def test_gate_timeout_falls_back_to_stop():
    g = _gate()
    g.offer(0, 0, 4, 2)
    assert not g.ready(10.4) and g.ready(10.5)
    res = g.close()
    np.testing.assert_array_equal(res.actions, [2, 1, 1])
    np.testing.assert_array_equal(res.fallback, [False, True, True])


@pytest.mark.parametrize(
    "args, error",
    [
        ((0, 0, 4, 99), "unknown action id 99"),
        ((0, 0, 5, 2), "arena is at episode 0 step 4"),
        ((0, 1, 4, 2), "arena is at episode 0 step 4"),
        ((1, 0, 4, 2), "for dead robot 1"),
        ((0, 0, 4, 0), "not available"),
        ((7, 0, 4, 2), "unknown robot index 7"),
    ],
)
def test_gate_rejects_bad_actions(args, error):
    g = _gate((True, False, True))
    with pytest.raises(BadAction, match=error):
        g.offer(*args)
    assert not g.answered[0]


def test_gate_late_and_duplicate_actions():
    g = _gate()
    with pytest.raises(LateAction):
        g.offer(0, 0, 3, 2)
    with pytest.raises(BadAction, match="stale"):
        g.offer(0, 0, 1, 2)
    g.offer(1, 0, 4, 2)
    with pytest.raises(BadAction, match="duplicate"):
        g.offer(1, 0, 4, 3)
    # free-running: the late answer to step 3 is used for robot 0; robot 2 falls back
    res = g.close(free_running=True)
    np.testing.assert_array_equal(res.actions, [2, 2, 1])
    np.testing.assert_array_equal(res.fallback, [False, False, True])


# ------------------------------------------------------------------------------ assembler
def _play(scenario="heterogeneous_melee", seed=5, fallback_at=None, version=0):
    """Play an episode with random valid actions; return (records, ground truth)."""
    env = sim.make_env(scenario, seed=0)
    info = env.get_env_info()
    n, K = env.n_agents, env.n_needs
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    recs, truth = [], {"obs": [], "state": [], "avail": [], "actions": [], "util": [], "rew": []}
    t, done = 0, False
    while True:
        obs, state, avail = env.get_obs(), env.get_state(), env.get_avail_actions()
        truth["obs"].append(obs.copy()), truth["state"].append(state.copy())
        truth["avail"].append(avail.copy())
        recs.append(
            (
                "state",
                None,
                tc.decode_state(tc.encode_state(0, t, done, state), info["state_shape"]),
            )
        )
        for i in range(n):
            recs.append(
                (
                    "obs",
                    i,
                    tc.decode_obs(
                        tc.encode_obs(0, t, done, obs[i], avail[i]),
                        info["obs_shape"],
                        info["n_actions"],
                    ),
                )
            )
        if done:
            break
        acts = np.array([rng.choice(np.flatnonzero(avail[i])) for i in range(n)])
        fb = np.zeros(n, bool)
        if fallback_at == t:
            fb[1] = True
            acts[1] = 1 if avail[1, 1] else acts[1]
        w = rng.dirichlet(np.ones(K)).astype(np.float32)
        for i in range(n):
            if avail[i, 1:].any() and not fb[i]:
                recs.append(("action", i, tc.ActionRecord(0, t, int(acts[i]), version)))
                recs.append(("needs", i, tc.VectorRecord(0, t, w, version)))
        r, done, inf = env.step(acts)
        u = env.get_utilities()
        truth["actions"].append(acts), truth["util"].append(u.copy()), truth["rew"].append(r)
        for i in range(n):
            recs.append(("utility", i, tc.VectorRecord(0, t, u[i].copy())))
        recs.append(
            (
                "step",
                None,
                tc.StepRecord(
                    0,
                    t,
                    r,
                    done,
                    inf["battle_won"],
                    inf["episode_limit"],
                    inf["enemies_killed"],
                    inf["allies_dead"],
                    acts,
                    fb,
                ),
            )
        )
        t += 1
    return info, recs, truth


def _feed(asm, recs, now=0.0):
    """Feed ``recs`` to ``asm``, as the trainer does after the arena announced their episodes."""
    for e in sorted({r.episode for _, _, r in recs}):
        asm.announce(e, now)
    for kind, i, r in recs:
        if i is None:
            getattr(asm, f"add_{kind}")(r, now)
        else:
            getattr(asm, f"add_{kind}")(i, r, now)


def _asm(info, **kw):
    return EpisodeAssembler(
        info["n_agents"],
        info["obs_shape"],
        info["n_actions"],
        info["state_shape"],
        info["n_needs"],
        **kw,
    )


def test_assembler_joins_shuffled_records_exactly():
    info, recs, truth = _play()
    random.Random(0).shuffle(recs)
    asm = _asm(info)
    _feed(asm, recs[: len(recs) // 2])
    assert asm.poll(0.0) == ([], [])
    _feed(asm, recs[len(recs) // 2 :])
    eps, drops = asm.poll(0.0)
    assert drops == [] and len(eps) == 1
    ep = eps[0]
    np.testing.assert_array_equal(ep.obs, np.stack(truth["obs"]))
    np.testing.assert_array_equal(ep.state, np.stack(truth["state"]))
    np.testing.assert_array_equal(ep.avail, np.stack(truth["avail"]))
    np.testing.assert_array_equal(ep.actions, np.stack(truth["actions"]))
    np.testing.assert_array_equal(ep.utilities, np.stack(truth["util"]))
    np.testing.assert_array_equal(ep.extrinsic, np.array(truth["rew"], np.float32))
    b = batch_from_episodes([ep, ep])
    T = ep.length
    assert b.obs.shape == (2, T + 1, info["n_agents"], info["obs_shape"])
    assert b.mask.sum().item() == 2 * T


def test_assembler_drops_incomplete_fallback_and_stale_with_reasons():
    info, recs, _ = _play()
    asm = _asm(info, grace_s=1.0)
    lost = [r for r in recs if not (r[0] == "action" and r[1] == 2 and r[2].step == 3)]
    _feed(asm, lost)
    assert asm.poll(0.5) == ([], [])
    eps, drops = asm.poll(2.0)
    assert eps == [] and len(drops) == 1 and "incomplete: missing action[3,2]" in drops[0][1]

    info, recs, _ = _play(fallback_at=2)
    asm = _asm(info)
    _feed(asm, recs)
    eps, drops = asm.poll(0.0)
    assert eps == [] and drops[0][1].startswith("fallback: step 2: robot 1")

    info, recs, _ = _play(version=3)
    asm = _asm(info)
    asm.min_version = 4
    _feed(asm, recs)
    eps, drops = asm.poll(0.0)
    assert eps == [] and drops[0][1].startswith("stale")
    assert dict(asm.dropped) == {"stale": 1}
    # late records of a closed episode are ignored
    _feed(asm, recs[:5])
    assert asm.poll(10.0) == ([], [])


@pytest.mark.parametrize("algorithm", ["ivdac_mix", "ivdac_sum", "vdac_mix", "ivrl_neutral"])
def test_assembled_episodes_feed_every_learner(algorithm):
    """The batch the trainer builds from topics is exactly the learner's Batch format."""
    from ivrl_ros.learning.learners import make_learner
    from ivrl_ros.learning.training_state import new_actor

    eps = []
    for seed in (5, 6):
        info, recs, _ = _play(seed=seed)
        asm = _asm(info)
        _feed(asm, recs)
        eps += asm.poll(0.0)[0]
    actor = new_actor("heterogeneous_melee", algorithm)
    learner = make_learner(actor, actor.env_info, actor.config)
    stats = learner.update(batch_from_episodes(eps))
    assert actor.version == 1 and np.isfinite(stats["loss"])


def test_gate_repeated_answer_after_the_step_is_not_an_error():
    g = _gate()
    for i, a in enumerate((2, 3, 4)):
        g.offer(i, 0, 4, a)
    g.close()
    avail = np.ones((3, A), np.int8)
    g.open(0, 5, np.ones(3, bool), avail, now=11.0)
    g.offer(1, 0, 4, 3)  # the same answer again (to a re-sent observation): ignored
    with pytest.raises(LateAction):
        g.offer(1, 0, 4, 2)  # a different late answer is still an error
    assert not g.answered.any()


def test_recorder_ready_round_trips_and_malformed_ones_are_refused():
    from std_msgs.msg import String

    msg = tc.encode_recorder_ready("/ivrl_record", ["/arena/step", "/ugv_0/obs"])
    assert tc.decode_recorder_ready(msg) == ("/ivrl_record", ["/arena/step", "/ugv_0/obs"])
    for data in (
        '{"node": "/r", "topics": 5}',
        '{"topics": ["/a"]}',
        '{"node": "/r", "topics": ["/a", 3]}',
        '["/a"]',
        "not json",
    ):
        with pytest.raises(tc.ContractError, match="recorder ready"):
            tc.decode_recorder_ready(String(data=data))
