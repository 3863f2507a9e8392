"""The torch-free agent backend: an exported Actor step (``onnx_export``) on ONNX Runtime.

    policy = OnnxPolicy(Path("policy.onnx").read_bytes())
    out = policy.step(obs, avail, agent_ids, h)            # StepOutputs, as Actor.step
    actions, needs_w = selection.select(out, greedy, rng)

One intra-op thread, no inter-op pool, no spin-waiting threads (a robot computer's core is
shared with the rest of its stack). Imports numpy and onnxruntime only.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from ..selection import StepOutputs

META_KEY = "ivrl_ros"  # = onnx_export.META_KEY (that module imports onnx, this one must not)
META_FORMAT = 1


class OnnxModelError(ValueError):
    """ONNX bytes that are no usable exported policy (unparsable, no ivrl_ros metadata, inputs or
    outputs that do not match it, non-finite outputs)."""


def session_options():
    """ONNX Runtime options for one robot: 1 intra-op thread, sequential, no spinning."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    so.add_session_config_entry("session.inter_op.allow_spinning", "0")
    so.log_severity_level = 3  # errors only: its warnings would go to the node's stderr
    return so


class OnnxPolicy:
    """An exported policy step; the attributes an agent node reads mirror :class:`Actor`'s."""

    def __init__(self, model: bytes):
        import onnxruntime as ort

        try:
            self.session = ort.InferenceSession(
                bytes(model), session_options(), providers=["CPUExecutionProvider"]
            )
        except Exception as e:  # ORT raises its own exception zoo for a bad model
            raise OnnxModelError(
                f"ONNX model not loadable ({type(e).__name__}: {str(e)[:200]})"
            ) from None
        try:
            meta = self.session.get_modelmeta().custom_metadata_map.get(META_KEY)
        except UnicodeDecodeError as e:  # a damaged model's metadata strings
            raise OnnxModelError(f"ONNX model metadata unusable ({e})") from None
        if meta is None:
            raise OnnxModelError(
                f"ONNX model has no {META_KEY!r} metadata (not made by "
                "ivrl_export / central_trainer)"
            )
        try:
            self.meta: dict[str, Any] = json.loads(meta)
            if self.meta.get("format") != META_FORMAT:
                raise OnnxModelError(
                    f"ONNX model metadata format {self.meta.get('format')!r} "
                    f"(this code reads {META_FORMAT})"
                )
            self.env_info = dict(self.meta["env_info"])
            self.version = int(self.meta["policy_version"])
            self.n_agents, self.obs_dim = int(self.meta["n_agents"]), int(self.meta["obs_dim"])
            self.n_actions, self.n_needs = int(self.meta["n_actions"]), int(self.meta["n_needs"])
            self.hidden_dim = int(self.meta["hidden_dim"])
            eps = self.meta.get("epsilon")
            self.epsilon = None if eps is None else float(eps)  # value learners' exploration
            if self.epsilon is not None and not 0.0 <= self.epsilon <= 1.0:
                raise OnnxModelError(f"ONNX model metadata epsilon {self.epsilon} is not in [0, 1]")
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            if isinstance(e, OnnxModelError):
                raise
            raise OnnxModelError(
                f"ONNX model metadata unusable ({type(e).__name__}: {e})"
            ) from None
        self.recurrent = self.hidden_dim > 0
        self._check_signature()
        self.outputs = ["logits", "probs", "needs_mean"] + (["h_out"] if self.recurrent else [])
        # a trial step: a model whose outputs are unusable is refused before it is acted with
        for agent in range(self.n_agents):
            out = self.step(
                np.zeros((1, self.obs_dim), np.float32),
                np.ones((1, self.n_actions), np.float32),
                np.array([agent]),
                np.zeros((1, self.hidden_dim), np.float32),
            )
            for name, value in zip(self.outputs, (out.logits, out.probs, out.needs_mean)):
                if not np.isfinite(value).all():
                    raise OnnxModelError(f"ONNX model gives non-finite {name} for agent {agent}")

    @classmethod
    def from_blob(cls, blob: bytes, key: bytes | None = None) -> OnnxPolicy:
        """The policy in an ONNX policy blob (``/trainer/policy_onnx``): frame checked as the
        weight blob's (``blobs``: size, sha256, HMAC under ``key``), the model as in
        ``__init__``, and its metadata's version must be the frame's. Raises
        blobs.WeightBlobError or :class:`OnnxModelError`."""
        from . import blobs

        version, model = blobs.decode_frame(blob, key, blobs.ONNX_MAGIC)
        policy = cls(model)
        if policy.version != version:
            raise OnnxModelError(
                f"model metadata says version {policy.version}, its blob header {version}"
            )
        return policy

    def fit_problems(self, other) -> list[str]:
        """How this policy's sizes differ from ``other``'s (an OnnxPolicy or Actor; [] = it
        can replace ``other`` mid-episode, recurrent state included)."""
        return [
            f"{k} {getattr(self, k)} (current {getattr(other, k)})"
            for k in ("obs_dim", "n_actions", "n_needs", "hidden_dim", "n_agents")
            if getattr(self, k) != getattr(other, k)
        ]

    def _check_signature(self) -> None:
        """Inputs and outputs named and sized as the metadata says."""
        want_in = {"obs": self.obs_dim, "avail": self.n_actions, "agent_id": None}
        want_out = {"logits": self.n_actions, "probs": self.n_actions, "needs_mean": self.n_needs}
        if self.recurrent:
            want_in["h"], want_out["h_out"] = self.hidden_dim, self.hidden_dim
        for what, got, want in (
            ("inputs", self.session.get_inputs(), want_in),
            ("outputs", self.session.get_outputs(), want_out),
        ):
            shapes = {a.name: a.shape for a in got}
            if set(shapes) != set(want):
                raise OnnxModelError(f"ONNX model {what} {sorted(shapes)}, expected {sorted(want)}")
            for name, size in want.items():
                if size is not None and (len(shapes[name]) != 2 or shapes[name][1] != size):
                    raise OnnxModelError(
                        f"ONNX model {what[:-1]} {name} has shape "
                        f"{shapes[name]}, expected [n, {size}]"
                    )

    def initial_hidden(self, n: int) -> np.ndarray:
        """Zero recurrent state (n, hidden_dim)."""
        return np.zeros((n, self.hidden_dim), np.float32)

    def step(
        self, obs: np.ndarray, avail: np.ndarray, agent_ids: np.ndarray, h: np.ndarray
    ) -> StepOutputs:
        """The network step (same as :meth:`Actor.step`): numpy in, :class:`StepOutputs` out."""
        feeds = {
            "obs": np.ascontiguousarray(obs, np.float32),
            "avail": np.ascontiguousarray(avail, np.float32),
            "agent_id": np.ascontiguousarray(agent_ids, np.int64),
        }
        if self.recurrent:
            feeds["h"] = np.ascontiguousarray(h, np.float32)
        got = dict(zip(self.outputs, self.session.run(self.outputs, feeds)))
        return StepOutputs(
            got["logits"],
            got["probs"],
            got["needs_mean"],
            got.get("h_out", feeds.get("h", h)),
            self.epsilon,
        )
