"""An agent node's policy: where it comes from, how it is checked, and how it is swapped.

Backend ``torch``: an ``ivrl_ros.learning.acting.Actor`` from a checkpoint (.pt), or built from
the trainer's latched actor spec and filled with its latched weight blob; later blobs hot-swap
its weights. Backend ``onnx``: an ``ivrl_ros.learning.deploy.onnx_policy.OnnxPolicy`` from an .onnx
file or from the trainer's latched ONNX policy blob; a later blob replaces it when it fits the
running one. Every blob is checked by the learning core (``ivrl_ros.learning.deploy.blobs``:
size cap, version range, sha256, and the HMAC with a key). At configure (start-up) a policy file
the robot cannot act from is a configuration error (SystemExit: the transition fails, and with
autostart the node exits); from a topic it is logged and the node keeps the policy it has, or
keeps waiting for one.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ivrl_ros.nodes import contract as tc


class AgentIndexError(ValueError):
    """The env's agent list has no slot for this node (namespace or ``agent_index``)."""


def agent_index(robot: str, names: list[str], n_agents: int, requested: int) -> int:
    """This robot's index in the env's agent list: ``requested`` if >= 0, else found by the
    namespace's robot name. Raises :class:`AgentIndexError` when there is no such slot."""
    idx = requested
    if idx < 0:
        if robot not in names:
            raise AgentIndexError(
                f"namespace /{robot} is not one of the env's agents {names}; "
                "set agent_index or the namespace"
            )
        idx = names.index(robot)
    if not 0 <= idx < n_agents:
        raise AgentIndexError(f"agent_index {idx} out of range 0..{n_agents - 1}")
    return idx


class AgentPolicy:
    """The policy one robot acts with (``actor``: an Actor or an OnnxPolicy, None until one
    arrives) and its index ``agent_id`` in the env; ``on_ready(source)`` is called each time a
    first policy is taken (warmed up), so the node can reset its clock and join the team."""

    def __init__(
        self,
        robot: str,
        log,
        key: bytes | None,
        backend: str,
        requested_index: int,
        accept_older: bool,
        on_ready: Callable[[str], None],
    ) -> None:
        self.robot, self.log, self.key = robot, log, key
        self.backend = backend
        self.requested_index = requested_index
        self.accept_older = accept_older
        self.on_ready = on_ready
        self.actor = None  # the policy acted with: an Actor (torch) or an OnnxPolicy
        self.agent_id = -1
        self.ids = np.array([-1], np.int64)
        self.pending_blob: bytes | None = None  # the latest weights, until a policy takes them
        self.spec_actor = None  # actor built from the spec, waiting for a blob that fits it

    # -- start-up: files -----------------------------------------------------------------------
    def from_checkpoint(self, path: str) -> None:
        """Start-up: a checkpoint this robot cannot act from is a configuration error (exit)."""
        from ivrl_ros.learning import checkpoint as ckpt
        from ivrl_ros.learning.acting import Actor

        try:
            actor = Actor.from_checkpoint(path)
            idx = self.index_in(actor)
            if not 0 <= actor.version <= ckpt.MAX_VERSION:
                raise ckpt.CheckpointError(
                    f"policy version {actor.version} out of range 0..{ckpt.MAX_VERSION}"
                )
        except (ckpt.CheckpointError, AgentIndexError) as e:
            self.log.error(f"{self.robot}: cannot act from checkpoint: {e}")
            raise SystemExit(f"agent: {e}") from None
        self.take(actor, idx, f"checkpoint {path}")

    def from_onnx_file(self, path: str) -> None:
        """Start-up (backend onnx): an ONNX file this robot cannot act from is a configuration
        error (exit)."""
        from ivrl_ros.learning.deploy.onnx_policy import OnnxModelError, OnnxPolicy

        try:
            with open(path, "rb") as f:
                model = f.read()
            if model[:4] == b"PK\x03\x04":  # torch.save's zip format: a checkpoint
                raise OnnxModelError(
                    "a torch checkpoint, not an ONNX model: act from it with backend torch, "
                    "or export it first (ivrl_export RUN -o policy.onnx)"
                )
            policy = OnnxPolicy(model)
            idx = self.index_in(policy)
        except OSError as e:
            raise SystemExit(f"agent: ONNX policy {path}: {e.strerror}") from None
        except (OnnxModelError, AgentIndexError) as e:
            self.log.error(f"{self.robot}: cannot act from ONNX policy {path}: {e}")
            raise SystemExit(f"agent: {path}: {e}") from None
        self.take(policy, idx, f"ONNX policy {path}")

    def index_in(self, actor) -> int:
        """This robot's index in ``actor``'s env (an Actor or an OnnxPolicy; raises
        :class:`AgentIndexError`)."""
        return agent_index(
            self.robot,
            list(actor.env_info.get("agent_names") or []),
            actor.n_agents,
            self.requested_index,
        )

    def take(self, actor, idx: int, source: str) -> None:
        """Act with ``actor`` as agent ``idx`` from now on (warmed up), then tell the node."""
        self.actor, self.agent_id = actor, idx
        self.pending_blob = self.spec_actor = None
        self.ids = np.array([idx], np.int64)
        # warm up (first calls allocate and dispatch slowly) before joining the team
        for _ in range(3):
            actor.step(
                np.zeros((1, actor.obs_dim), np.float32),
                np.ones((1, actor.n_actions), np.float32),
                self.ids,
                np.zeros((1, actor.hidden_dim), np.float32),
            )
        self.log.info(
            f"{self.robot}: policy version {actor.version} from {source} "
            f"(agent index {idx}, backend {self.backend})"
        )
        self.on_ready(source)

    # -- from the trainer: torch ------------------------------------------------------------------
    def on_spec(self, msg) -> None:
        """The trainer's actor spec: build the policy skeleton a weight blob will fill."""
        if self.actor is not None:
            return
        from ivrl_ros.learning.acting import Actor

        try:
            spec = tc.decode_json(msg, "actor spec")
            if self.key is not None:
                tc.verify_json(spec, self.key, "actor spec")
            actor = Actor(spec["algo"], spec["env_info"], spec.get("needs_preset"))
        except (tc.ContractError, KeyError, TypeError, ValueError) as e:
            self.log.error(f"{self.robot}: bad actor spec on {tc.TRAINER_ACTOR_SPEC}: {e}")
            return
        self.spec_actor = actor
        if self.pending_blob is not None:  # the weights came first
            self.adopt(actor, self.pending_blob)

    def on_weights(self, msg) -> None:
        """The trainer's latest weights: hot-swap them in, or adopt them with the spec's actor."""
        from ivrl_ros.learning.deploy import blobs

        try:
            blob = tc.decode_blob(msg, blobs.MAX_FRAME_BYTES)
        except tc.ContractError as e:  # refused before the bytes are copied
            self.log.error(f"{self.robot}: rejected {e}")
            return
        if self.actor is not None:
            self.hot_swap(blob)
            return
        self.pending_blob = blob  # kept until a spec it fits arrives
        if self.spec_actor is not None:
            self.adopt(self.spec_actor, blob)

    def adopt(self, actor, blob: bytes) -> None:
        """First policy from the trainer: ``blob`` into the spec's ``actor``. Anything wrong is
        logged and the node keeps waiting (a callback never exits the node)."""
        from ivrl_ros.learning import checkpoint as ckpt

        try:
            actor.load_weights_blob(blob, self.key)
            idx = self.index_in(actor)
        except ckpt.WeightBlobError as e:
            self.log.error(f"{self.robot}: rejected weight blob ({len(blob)} bytes): {e}")
            return
        except AgentIndexError as e:
            self.log.error(f"{self.robot}: rejected actor spec on {tc.TRAINER_ACTOR_SPEC}: {e}")
            return
        self.take(actor, idx, tc.TRAINER_WEIGHTS)

    def hot_swap(self, blob: bytes) -> None:
        """New weights for the running policy; a bad or older blob is logged and ignored."""
        from ivrl_ros.learning import checkpoint as ckpt

        actor = self.actor
        try:
            version = ckpt.blob_version(blob)
            if version < actor.version and not self.accept_older:
                self.log.warn(
                    f"{self.robot}: ignoring weights version {version}, older than the "
                    f"current {actor.version}"
                )
                return
            actor.load_weights_blob(blob, self.key)
        except ckpt.WeightBlobError as e:
            self.log.error(f"{self.robot}: rejected weight blob ({len(blob)} bytes): {e}")
            return
        self.log.info(f"{self.robot}: hot-swapped to policy version {actor.version}")

    # -- from the trainer: onnx -------------------------------------------------------------------
    def on_onnx(self, msg) -> None:
        """The trainer's latest ONNX policy (backend onnx): the first policy, or a hot swap. A
        bad, older or misfitting model is logged and the current policy stays."""
        from ivrl_ros.learning.deploy import blobs
        from ivrl_ros.learning.deploy.onnx_policy import OnnxModelError, OnnxPolicy

        try:
            blob = tc.decode_blob(msg, blobs.MAX_FRAME_BYTES)
        except tc.ContractError as e:  # refused before the bytes are copied
            self.log.error(f"{self.robot}: rejected {e}")
            return
        current = self.actor
        try:
            version = blobs.check_frame_header(blob, blobs.ONNX_MAGIC)
            if current is not None and version < current.version and not self.accept_older:
                self.log.warn(
                    f"{self.robot}: ignoring ONNX policy version {version}, older "
                    f"than the current {current.version}"
                )
                return
            policy = OnnxPolicy.from_blob(blob, self.key)
            idx = self.index_in(policy)
            bad = [] if current is None else policy.fit_problems(current)
            if current is not None and (bad or idx != self.agent_id):
                raise OnnxModelError(
                    "does not fit the running policy: " + ", ".join(bad or [f"agent index {idx}"])
                )
        except (blobs.WeightBlobError, OnnxModelError, AgentIndexError) as e:
            self.log.error(f"{self.robot}: rejected ONNX policy blob ({len(blob)} bytes): {e}")
            return
        if current is None:
            self.take(policy, idx, tc.TRAINER_POLICY_ONNX)
            return
        self.actor = policy  # the hidden state carries over: same architecture
        self.log.info(f"{self.robot}: hot-swapped to policy version {policy.version}")
