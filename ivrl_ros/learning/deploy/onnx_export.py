"""Export an Actor's network step to ONNX (``ivrl_export RUN -o policy.onnx``).

The graph is :meth:`ivrl_ros.learning.acting.Actor.step_tensors`, node for node, built from the
actor's parameters with ``onnx.helper`` (milliseconds, so ``central_trainer`` exports on every
update; ``torch.onnx.export`` takes seconds and needs onnxscript). A test holds the two to
1e-5 on recorded observations.

    inputs   obs float32 [n, obs_dim], avail float32 [n, n_actions] (1 = available),
             agent_id int64 [n], h float32 [n, hidden] (GRU policies and frame-stacking MLPs only)
    outputs  logits [n, n_actions] (masked), probs [n, n_actions], needs_mean [n, n_needs],
             h_out [n, hidden] (as h)

Agent ids route each row to its parameter group (robot kind) and its one-hot inputs, as in
training; every group's trunk runs on every row and ``Where`` picks the row's own (the groups
are few and the networks tiny, so this costs less than a dynamic gather would). The model's
``ivrl_ros`` metadata entry (JSON) carries the policy version, the env description and what the
agent needs to act (:data:`META_KEY`); the ONNX Runtime side is :mod:`onnx_policy`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

META_KEY = "ivrl_ros"
META_FORMAT = 1
OPSET = 17
MASKED_LOGIT = -1e10  # networks.masked_logits


class _Graph:
    """A small builder: constants, nodes and fresh value names."""

    def __init__(self):
        self.nodes: list = []
        self.inits: list = []
        self.count = 0

    def name(self, hint: str) -> str:
        self.count += 1
        return f"{hint}_{self.count}"

    def const(self, value, hint: str = "c", dtype=np.float32) -> str:
        name = self.name(hint)
        self.inits.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
        return name

    def op(
        self,
        op_type: str,
        inputs: list[str],
        hint: str = "",
        n_out: int = 1,
        out: list[str] | None = None,
        **attrs,
    ) -> Any:
        outs = out or [self.name(hint or op_type.lower()) for _ in range(n_out)]
        self.nodes.append(helper.make_node(op_type, inputs, outs, **attrs))
        return outs[0] if n_out == 1 else outs

    def linear(self, x: str, w: np.ndarray, b: np.ndarray, hint: str) -> str:
        """x [n, in] @ w.T + b (torch nn.Linear layout)."""
        return self.op(
            "Gemm", [x, self.const(w, hint + "_w"), self.const(b, hint + "_b")], hint, transB=1
        )


def _gru_gates(w: np.ndarray, hidden: int) -> np.ndarray:
    """torch GRU gate blocks (r, z, n) -> ONNX order (z, r, h)."""
    r, z, n = w[:hidden], w[hidden : 2 * hidden], w[2 * hidden :]
    return np.concatenate([z, r, n], 0)


def _pick(g: _Graph, per_group: list[str], is_group: list[str]) -> str:
    """Row-wise choice of each row's own group output (exact: no arithmetic mixing)."""
    out = per_group[0]
    for value, mask in zip(per_group[1:], is_group[1:]):
        out = g.op("Where", [mask, value, out], "pick")
    return out


def actor_meta(actor) -> dict[str, Any]:
    """The model's ``ivrl_ros`` metadata: version, env, and the inputs / outputs it has."""
    from ..training_state import jsonable

    cfg = actor.config
    return {
        "format": META_FORMAT,
        "policy_version": int(actor.version),
        "env_info": jsonable(actor.env_info),
        "needs": cfg.needs,
        "arch": cfg.model.arch,
        "hidden_dim": int(actor.hidden_dim),
        "n_agents": actor.n_agents,
        "obs_dim": actor.obs_dim,
        "n_actions": actor.n_actions,
        "n_needs": actor.n_needs,
        "epsilon": actor.exploration_rate(),
    }


def export_actor(actor) -> bytes:
    """The serialised ONNX model of ``actor``'s network step (see the module docstring)."""
    sd = {k: v.detach().cpu().numpy().astype(np.float32) for k, v in actor.state_dict().items()}
    meta = actor_meta(actor)
    n_ag, d, A, K, H = (
        actor.n_agents,
        actor.obs_dim,
        actor.n_actions,
        actor.n_needs,
        actor.hidden_dim,
    )
    m, recurrent = actor.config.model, actor.recurrent
    g = _Graph()
    # preprocessing (Actor.preprocess): obs (a frame-stacking MLP: then the earlier frames, its
    # state h), agent-id one-hot, kind one-hot
    frames = "obs"
    if actor.frames > 1:
        frames = g.op("Concat", ["obs", "h"], "frames", axis=1)
        g.op(
            "Slice",
            [
                frames,
                g.const([0], "s", np.int64),
                g.const([H], "e", np.int64),
                g.const([1], "axes", np.int64),
            ],
            out=["h_out"],
        )
    parts = [frames]
    if m.agent_id_onehot:
        parts.append(g.op("Gather", [g.const(np.eye(n_ag), "id_onehot"), "agent_id"], axis=0))
    kinds = actor.agent_kind.numpy()
    if m.kind_onehot:
        parts.append(
            g.op(
                "Gather", [g.const(np.eye(actor.n_kinds)[kinds], "kind_onehot"), "agent_id"], axis=0
            )
        )
    x = g.op("Concat", parts, "x", axis=1) if len(parts) > 1 else frames
    group = g.op(
        "Unsqueeze",
        [
            g.op(
                "Gather",
                [g.const(actor.agent_group.numpy(), "group", np.int64), "agent_id"],
                axis=0,
            ),
            g.const([1], "axes", np.int64),
        ],
    )
    is_group = [
        g.op("Equal", [group, g.const([[k]], "g", np.int64)]) for k in range(actor.n_groups)
    ]
    # policy trunks (networks.Trunk), one per group
    logits_g, h_g = [], []
    for k in range(actor.n_groups):
        p = f"policy.nets.{k}."
        z = g.op("Relu", [g.linear(x, sd[p + "fc1.weight"], sd[p + "fc1.bias"], f"pi{k}_fc1")])
        if recurrent:
            w = _gru_gates(sd[p + "rnn.weight_ih_l0"], H)[None]
            r = _gru_gates(sd[p + "rnn.weight_hh_l0"], H)[None]
            b = np.concatenate(
                [_gru_gates(sd[p + "rnn.bias_ih_l0"], H), _gru_gates(sd[p + "rnn.bias_hh_l0"], H)]
            )[None]
            axis0 = g.const([0], "axes", np.int64)
            _, yh = g.op(
                "GRU",
                [
                    g.op("Unsqueeze", [z, axis0]),
                    g.const(w, f"pi{k}_W"),
                    g.const(r, f"pi{k}_R"),
                    g.const(b, f"pi{k}_B"),
                    "",
                    g.op("Unsqueeze", ["h", axis0]),
                ],
                f"pi{k}_gru",
                n_out=2,
                hidden_size=H,
                linear_before_reset=1,
            )
            z = g.op("Squeeze", [yh, axis0])
            h_g.append(z)
        else:
            z = g.op("Relu", [g.linear(z, sd[p + "fc2.weight"], sd[p + "fc2.bias"], f"pi{k}_fc2")])
        logits_g.append(g.linear(z, sd[p + "head.weight"], sd[p + "head.bias"], f"pi{k}_head"))
    raw = _pick(g, logits_g, is_group)
    unavailable = g.op("LessOrEqual", ["avail", g.const(0.0)])
    g.op("Where", [unavailable, g.const(MASKED_LOGIT), raw], out=["logits"])
    g.op("Softmax", ["logits"], out=["probs"], axis=-1)
    outputs = [("logits", A), ("probs", A), ("needs_mean", K)]
    # needs (networks.NeedsMLP, then softmax) or the fixed weights
    if actor.needs is None:
        rows = g.op(
            "Slice",
            [g.op("Shape", ["obs"]), g.const([0], "s", np.int64), g.const([1], "e", np.int64)],
        )
        shape = g.op("Concat", [rows, g.const([K], "k", np.int64)], axis=0)
        g.op("Expand", [g.const(sd["fixed_needs"][None], "fixed_needs"), shape], out=["needs_mean"])
    else:
        z_g = []
        for k in range(actor.n_groups):
            p = f"needs.nets.{k}."
            z = g.op("Relu", [g.linear(x, sd[p + "fc1.weight"], sd[p + "fc1.bias"], f"nd{k}_fc1")])
            z = g.op("Relu", [g.linear(z, sd[p + "fc2.weight"], sd[p + "fc2.bias"], f"nd{k}_fc2")])
            z_g.append(g.linear(z, sd[p + "head.weight"], sd[p + "head.bias"], f"nd{k}_head"))
        z = _pick(g, z_g, is_group)
        g.op("Softmax", [z], out=["needs_mean"], axis=-1)
    inputs = [
        helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["n", d]),
        helper.make_tensor_value_info("avail", TensorProto.FLOAT, ["n", A]),
        helper.make_tensor_value_info("agent_id", TensorProto.INT64, ["n"]),
    ]
    if recurrent:
        g.op("Identity", [_pick(g, h_g, is_group)], out=["h_out"])
    if H:
        inputs.append(helper.make_tensor_value_info("h", TensorProto.FLOAT, ["n", H]))
        outputs.append(("h_out", H))
    graph = helper.make_graph(
        g.nodes,
        "ivrl_actor_step",
        inputs,
        [helper.make_tensor_value_info(o, TensorProto.FLOAT, ["n", size]) for o, size in outputs],
        initializer=g.inits,
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", OPSET)],
        producer_name="ivrl_ros",
        ir_version=8,
        doc_string="ivrl_ros Actor network step (policy + needs); "
        "see ivrl_ros.learning.deploy.onnx_export",
    )
    helper.set_model_props(model, {META_KEY: json.dumps(meta, separators=(",", ":"))})
    onnx.checker.check_model(model)
    return model.SerializeToString()


def export_checkpoint(run: str | Path, out: str | Path) -> dict[str, Any]:
    """``run`` (a run folder or its checkpoint.pt) -> ONNX file ``out``; returns its metadata."""
    from ..acting import Actor

    actor = Actor.from_checkpoint(run)
    data = export_actor(actor)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_bytes(data)
    tmp.replace(out)
    return actor_meta(actor)


def main(argv=None) -> int:
    """``ivrl_export RUN -o policy.onnx``."""
    ap = argparse.ArgumentParser(
        prog="ivrl_export",
        description=(
            "Export a checkpoint's acting networks (policy + needs, GRU state as explicit input and "
            "output) to ONNX, for agent_node --ros-args -p backend:=onnx -p checkpoint:=FILE."
        ),
    )
    ap.add_argument("run", help="run folder (its checkpoint.pt) or checkpoint file")
    ap.add_argument("-o", "--output", default="policy.onnx", help="ONNX file to write")
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    import torch

    torch.set_num_threads(1)
    from ..checkpoint import CheckpointError

    try:
        meta = export_checkpoint(a.run, a.output)
    except CheckpointError as e:
        print(f"ivrl_export: {e}", file=sys.stderr)
        return 2
    env = meta["env_info"]
    print(
        f"ivrl_export: {a.output}: policy version {meta['policy_version']}, "
        f"{env.get('scenario')} ({meta['n_agents']} agents, obs {meta['obs_dim']}, "
        f"{meta['n_actions']} actions, {meta['n_needs']} needs, {meta['arch']})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
