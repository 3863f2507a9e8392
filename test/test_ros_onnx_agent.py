"""agent_node backend:=onnx as a real process over DDS: no torch in the process, the torch
backend's greedy actions and needs weights, hot swaps from /trainer/policy_onnx, bad blobs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rcl_interfaces.msg import Log
from std_msgs.msg import UInt8MultiArray
from test_ros_agent import ROBOT, SCENARIO, Rig

from ivrl_ros.learning.deploy import blobs
from ivrl_ros.learning.deploy.onnx_export import export_actor, export_checkpoint
from ivrl_ros.learning.selection import select
from ivrl_ros.learning.training_state import TrainingState, new_actor
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos

pytestmark = pytest.mark.timeout(240)
KEY = b"onnx-test-key-0123456789abcdef"
# ROBOT keeps its checkpoint's model: a version above every one the tests publish, so the
# acting test compares against that model whatever ran before. SWAPPER takes the hot swaps.
PINNED, SWAPPER = 10**6, "ugv_1"


def _mapped_libraries(pid: int) -> set[str]:
    """The shared objects a process has mapped (what it really imported, its children aside)."""
    return {
        Path(line.split()[-1]).name
        for line in Path(f"/proc/{pid}/maps").read_text().splitlines()
        if ".so" in line
    }


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("onnx_agent")
    r = Rig(tmp, offset=37)
    r.onnx_pub = r.probe.publisher(tc.TRAINER_POLICY_ONNX, UInt8MultiArray, qos.LATCHED_QOS)
    r.actor = new_actor(SCENARIO, seed=2, version=PINNED)
    for robot, actor in ((ROBOT, r.actor), (SWAPPER, new_actor(SCENARIO, seed=2, version=2))):
        ck = tmp / robot / "checkpoint.pt"
        TrainingState(actor).save(ck)
        export_checkpoint(ck.parent, tmp / f"{robot}.onnx")  # what ivrl_export writes
    (tmp / "key").write_bytes(KEY)
    try:
        for robot in (ROBOT, SWAPPER):
            r.add_robot(
                robot,
                "backend:=onnx",
                f"checkpoint:={tmp / f'{robot}.onnx'}",
                "greedy:=true",
                f"weights_key_file:={tmp / 'key'}",
            )
        yield r
    finally:
        r.close()


def _publish_onnx(rig, actor, key=KEY) -> None:
    rig.onnx_pub.publish(
        tc.encode_blob(
            blobs.encode_frame(export_actor(actor), actor.version, key, blobs.ONNX_MAGIC),
            actor.version,
            "onnx_blob",
        )
    )


def test_onnx_agent_imports_no_torch_and_acts_like_the_torch_backend(rig):
    """Greedy actions and needs weights of the torch Actor (same hidden state over an episode)."""
    mark = rig.log_mark()
    h = np.zeros((1, rig.actor.hidden_dim), np.float32)
    for k in range(12):
        obs = rig.env.get_obs()[0].astype(np.float32)
        a, w, _, avail = rig.act(new_episode=(k == 0))
        out = rig.actor.step(obs[None], avail[None].astype(np.float32), np.array([0]), h)
        h = out.hidden
        action, needs = select(out, True, np.random.default_rng())
        assert (a.action, a.policy_version) == (int(action[0]), PINNED)
        assert np.abs(w.values - needs[0]).max() <= 1e-5
        others = [int(np.flatnonzero(av)[0]) for av in rig.env.get_avail_actions()[1:]]
        rig.env.step([a.action] + others)
    libs = _mapped_libraries(rig.nodes.procs[ROBOT].pid)
    assert any(
        name.startswith("libonnxruntime") or name.startswith("onnxruntime_pybind") for name in libs
    ), sorted(libs)
    assert not [name for name in libs if "torch" in name], sorted(libs)
    assert not [m.msg for m in rig.probe.rosout[mark:] if m.level >= Log.ERROR]


def test_onnx_hot_swap_and_refused_blobs_keep_the_last_good_policy(rig):
    v_old, v, vb = rig.next_version(), rig.next_version(), rig.next_version()
    new = new_actor(SCENARIO, seed=3, version=v)
    _publish_onnx(rig, new)
    rig.probe.wait_for(
        lambda: rig.probe.logs("agent", None, f"{SWAPPER}: hot-swapped to policy version {v}"),
        20,
        "ONNX hot swap",
    )
    assert rig.act(SWAPPER)[0].policy_version == v
    # the refused blobs are newer than the running model: refused for what they are
    good = blobs.encode_frame(
        export_actor(new_actor(SCENARIO, seed=4, version=vb)), vb, KEY, blobs.ONNX_MAGIC
    )
    other_env = new_actor("homogeneous_long_range", seed=0, version=vb)
    bad = {
        "signature mismatch": blobs.encode_frame(
            export_actor(new), vb, b"another-key-0123456789", blobs.ONNX_MAGIC
        ),
        "unsigned ONNX policy blob": blobs.encode_frame(
            export_actor(new), vb, None, blobs.ONNX_MAGIC
        ),
        "checksum mismatch": good[:-1] + bytes([good[-1] ^ 1]),
        "(a weight blob)": new.weights_blob(KEY),
        "not loadable": blobs.encode_frame(b"\x08\x07not an onnx model", vb, KEY, blobs.ONNX_MAGIC),
        "does not fit the running policy": blobs.encode_frame(
            export_actor(other_env), vb, KEY, blobs.ONNX_MAGIC
        ),
    }
    for error, blob in bad.items():
        mark = rig.log_mark()
        rig.onnx_pub.publish(tc.encode_blob(blob, vb, "onnx_blob"))
        log = rig.expect_error(f"{SWAPPER}: rejected ONNX policy blob", "agent", since=mark)
        assert error in log.msg, log.msg
        assert rig.act(SWAPPER)[0].policy_version == v  # still the last good model
    _publish_onnx(rig, new_actor(SCENARIO, seed=5, version=v_old))
    rig.probe.wait_for(
        lambda: rig.probe.logs(
            "agent", Log.WARN, f"{SWAPPER}: ignoring ONNX policy version {v_old}"
        ),
        10,
        "older model",
    )
    assert rig.act(SWAPPER)[0].policy_version == v
    assert rig.nodes.procs[SWAPPER].poll() is None


def test_late_onnx_agent_adopts_the_latched_model(rig, tmp_path):
    latest = new_actor(SCENARIO, seed=6, version=rig.next_version())
    _publish_onnx(rig, latest)
    (tmp_path / "key").write_bytes(KEY)
    rig.add_robot("uav_3", "backend:=onnx", f"weights_key_file:={tmp_path / 'key'}")
    # the agent subscribes to its observations once it has the model; its log line comes over
    # /rosout on its own path, so wait for it (an assert here failed once in a loaded CI run)
    rig.probe.wait_for(
        lambda: rig.probe.logs(
            "agent", None, f"uav_3: policy version {latest.version} from /trainer/policy_onnx"
        ),
        30,
        "uav_3's log of the latched model",
    )
    assert rig.act(robot="uav_3")[0].policy_version == latest.version


def test_the_onnx_code_path_imports_no_torch(rig, tmp_path):
    """What agent_node runs with backend onnx, imported in a fresh interpreter: sys.modules holds
    no torch afterwards (the node process itself is checked above through its mapped libraries)."""
    import subprocess
    import sys

    (tmp_path / "policy.onnx").write_bytes(export_actor(rig.actor))
    code = (
        "import sys, numpy as np\n"
        "import ivrl_ros.nodes.agent_node, ivrl_ros.nodes.cli, ivrl_ros.nodes.contract\n"
        "from ivrl_ros.learning import selection\n"
        "from ivrl_ros.learning.deploy import blobs\n"
        "from ivrl_ros.learning.deploy.onnx_policy import OnnxPolicy\n"
        f"p = OnnxPolicy(open({str(tmp_path / 'policy.onnx')!r}, 'rb').read())\n"
        "out = p.step(np.zeros((1, p.obs_dim), np.float32), np.ones((1, p.n_actions), np.float32),"
        " np.array([0]), p.initial_hidden(1))\n"
        "selection.select(out, False, np.random.default_rng(0))\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'torch'))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=str(Path(__file__).resolve().parents[1]),
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout


@st.composite
def onnx_blobs(draw, model: bytes, version: int):
    """Hostile /trainer/policy_onnx payloads: random bytes, a damaged header or payload, and
    damaged *models* in correctly signed frames (so ONNX Runtime itself has to parse them)."""
    good = blobs.encode_frame(model, version, KEY, blobs.ONNX_MAGIC)
    kind = draw(st.sampled_from(["random", "header", "truncate", "flip", "model", "model_cut"]))
    if kind == "random":
        return draw(st.binary(max_size=300))
    b = bytearray(good)
    if kind == "header":
        off = draw(st.integers(8, blobs.HEADER_SIZE - 1))
        b[off] ^= draw(st.integers(1, 255))
        return bytes(b)
    if kind == "truncate":
        return bytes(b[: draw(st.integers(0, len(b) - 1))])
    if kind == "flip":
        b[draw(st.integers(blobs.HEADER_SIZE, len(b) - 1))] ^= 1 << draw(st.integers(0, 7))
        return bytes(b)
    m = bytearray(model)
    if kind == "model":
        for _ in range(draw(st.integers(1, 8))):
            m[draw(st.integers(0, len(m) - 1))] = draw(st.integers(0, 255))
    else:
        m = m[: draw(st.integers(0, len(m) - 1))]
    return blobs.encode_frame(bytes(m), version, KEY, blobs.ONNX_MAGIC)


@settings(
    max_examples=15,
    deadline=None,
    derandomize=True,
    suppress_health_check=[
        HealthCheck.function_scoped_fixture,
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
    ],
)
@given(data=st.data())
def test_fuzzed_onnx_blobs_never_break_the_onnx_agent(rig, data):
    """Whatever arrives on /trainer/policy_onnx: the node lives, says what it did with it (a
    specific refusal or a hot swap; never the callback guard's "unexpected error") and acts."""
    version = rig.act(SWAPPER)[0].policy_version
    blob = data.draw(
        onnx_blobs(export_actor(new_actor(SCENARIO, seed=8, version=version)), version)
    )
    said = lambda: [
        m
        for m in rig.probe.logs("agent")
        if SWAPPER in m.msg
        and ("rejected" in m.msg or "hot-swapped" in m.msg or "ignoring" in m.msg)
    ]
    n0 = len(said())
    rig.onnx_pub.publish(tc.encode_blob(blob, version, "onnx_blob"))
    rig.probe.wait_for(lambda: len(said()) > n0, 20, "the ONNX blob's refusal or hot swap")
    assert rig.nodes.procs[SWAPPER].poll() is None, rig.nodes.log(SWAPPER)[-3000:]
    assert not rig.probe.logs("agent", Log.ERROR, "unexpected error")
    a, w, _, avail = rig.act(SWAPPER)
    assert avail[a.action] == 1 and abs(float(w.values.sum()) - 1) < 1e-4
