"""central_trainer: the centralised IVDAC update over the ROS graph (CTDE).

Subscribes to every robot's ``obs``, ``action``, ``needs`` and ``utility`` and to the arena's
``/arena/state``, ``/arena/step``, ``/arena/episode`` and ``/arena/info``; joins them into exact
multi-agent episodes by (episode, step) (``assembler``, routed per arena by
``trainer_routing``; with ``arenas`` '/arena_0 /arena_1' it
does so for each of several arenas, each in its own world namespace, with an assembler per arena,
and learns from all of them; an episode counts only once its arena's ``/arena/episode`` start
arrived, signed when a key is set, so forged episode ids are refused as bad input), drops
incomplete, fallback or
stale-version episodes (counted and logged), and once it holds ``batch_episodes`` complete
episodes runs one update of the learning core's learner (IVDAC-mix / IVDAC-sum / VDAC, chosen by
``algorithm``). After each update it writes an atomic checkpoint, then publishes the new weights
on ``/trainer/weights`` (reliable, transient_local, depth 1; blob with version + sha256), the
same policy exported to ONNX on ``/trainer/policy_onnx`` (same QoS, version and signature; for
agents with ``backend:=onnx``) and a JSON line on ``/trainer/metrics``. ``--resume`` (or ``resume:=true``) continues from
``checkpoint_path``; ``init_checkpoint`` warm-starts from a fast-trainer checkpoint.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import sim
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.assembler import Episode
from ivrl_ros.nodes.cli import Param, declare, key_from, main_for, running
from ivrl_ros.nodes.diagnostics import ERROR, OK, Diagnostics
from ivrl_ros.nodes.trainer_routing import ArenaRouter
from sim.config import ConfigError

if TYPE_CHECKING:
    from ivrl_ros.learning.training_state import TrainingState

# The learning core (torch) is imported where it is used, so that --help answers at once.

PARAMS = (
    Param(
        "scenario",
        sim.DEFAULT_SCENARIO,
        "sim scenario the arena runs (checked against /arena/info)",
    ),
    Param(
        "algorithm",
        "ivdac_mix",
        "config/algorithms/<name>.yaml or a path (ivdac_mix, ivdac_sum, vdac_mix, ...)",
    ),
    Param(
        "algo_overrides",
        "",
        "algorithm fields of fresh or warm-started weights, 'lr=0.001 "
        "entropy_coef=0.02' (the fast trainer's --set algo.<field>=...)",
    ),
    Param(
        "arenas",
        "",
        "worlds (namespaces) of the arenas to learn from, space-separated, "
        "e.g. '/arena_0 /arena_1' (empty: the one arena at the root)",
    ),
    Param("batch_episodes", 8, "complete episodes per update"),
    Param(
        "max_policy_lag",
        4,
        "use episodes acted by policies up to this many versions old "
        "(V-trace corrects them; older ones are dropped as stale)",
    ),
    Param("checkpoint_path", "runs/ros/checkpoint.pt", "atomic checkpoint written after updates"),
    Param("checkpoint_every", 1, "write the checkpoint every N updates"),
    Param("resume", False, "resume from checkpoint_path (weights, optimiser, version, counters)"),
    Param("init_checkpoint", "", "warm-start weights from this (e.g. fast-trainer) checkpoint"),
    Param("seed", 0, "torch seed of fresh weights"),
    Param(
        "mode", "lockstep", "lockstep (reliable per-step QoS) or free (sensor-data QoS)", tc.MODES
    ),
    Param("grace_seconds", 3.0, "wait this long after an episode's end for its last records"),
    Param("max_updates", 0, "stop updating after this many updates (0 = unlimited)"),
    Param("episode_dump_dir", "", "write every assembled episode as .npz here (debugging/tests)"),
    Param("torch_threads", 1, "torch intra-op threads"),
    Param(
        "weights_key_file",
        "",
        "shared key file: sign weights and actor spec with it "
        "(empty: $IVRL_WEIGHTS_KEY_FILE, else unsigned)",
    ),
)


class CentralTrainer:
    """The ROS side of training: batching, publishing, logging. The arenas' inputs are its
    ArenaRouter's; the training state (actor, learner, counters, checkpoints) is the learning
    core's TrainingState."""

    def __init__(self, args=None):
        import torch
        from rclpy.node import Node

        self.node = node = Node("central_trainer")
        self.p = p = declare(node, PARAMS)
        if args is not None and getattr(args, "resume", False):
            p["resume"] = True
        self.log = node.get_logger()
        torch.set_num_threads(int(p["torch_threads"]))
        self.ckpt_path = Path(p["checkpoint_path"])
        self.key = key_from(p["weights_key_file"])
        self.state, source = self._training_state()  # the learning core's TrainingState
        self.actor, self.learner = self.state.actor, self.state.learner
        self.env_info = self.state.env_info
        self.names = list(self.env_info["agent_names"])
        self.n = int(self.env_info["n_agents"])
        try:
            self.worlds = tc.parse_worlds(str(p["arenas"]))
        except ValueError as e:
            raise SystemExit(f"central_trainer: arenas: {e}") from None
        cfg = self.state.algo
        # V-trace (the IVDAC / VDAC learner) corrects for acting with older policies; for the
        # other learners every episode must be on-policy
        self.max_lag = int(p["max_policy_lag"]) if cfg.corrects_policy_lag else 0
        if self.max_lag != int(p["max_policy_lag"]):
            self.log.info(
                f"central_trainer: learner {cfg.learner!r} does not correct for policy lag: "
                "max_policy_lag 0 (on-policy episodes only)"
            )
        self.fatal: str | None = None  # set when training must stop (e.g. arena/env mismatch)
        self.busy_s = 0.0  # seconds spent in updates (not listening)
        # one assembler per arena (each numbers its own episodes), fed by its topics
        self.router = ArenaRouter(
            node,
            self.worlds,
            self.env_info,
            p["scenario"],
            p["mode"],
            float(p["grace_seconds"]),
            self.key,
            self.listening_time,
            self.stop_training,
        )
        self.router.set_min_version(self.actor.version - self.max_lag)
        self.batch: list[Episode] = []
        self.dump_dir = Path(p["episode_dump_dir"]) if p["episode_dump_dir"] else None
        if self.dump_dir is not None:
            self.dump_dir.mkdir(parents=True, exist_ok=True)
        self._make_publishers()
        self.timer = node.create_timer(0.1, self.on_timer)
        self.weight_publishers = 1
        self.graph_timer = node.create_timer(2.0, self.check_publishers)
        self.publish_weights()
        self.diagnostics = Diagnostics(node, "trainer", self.report)
        cfg = self.state.algo
        self.log.info(
            f"central_trainer: {cfg.name} (learner {cfg.learner}, needs {cfg.needs}) "
            f"on {p['scenario']}, {source}, policy version {self.actor.version}"
        )

    def _training_state(self) -> tuple[TrainingState, str]:
        """Resume (``resume``), warm-start (``init_checkpoint``) or start fresh; -> (state, how)."""
        from ivrl_ros.learning.algo_config import algo_with_overrides
        from ivrl_ros.learning.checkpoint import CheckpointError
        from ivrl_ros.learning.training_state import TrainingState

        p = self.p
        overrides = str(p["algo_overrides"]).split()
        try:
            if p["resume"] and self.ckpt_path.exists():
                state = TrainingState.from_checkpoint(
                    self.ckpt_path, resume=True, algo_overrides=overrides
                )
                how = f"resumed {self.ckpt_path}"
            elif p["init_checkpoint"]:
                if p["resume"]:
                    self.log.warn(f"resume: no checkpoint at {self.ckpt_path}; warm start instead")
                state = TrainingState.from_checkpoint(
                    p["init_checkpoint"], resume=False, algo_overrides=overrides
                )
                how = f"warm start {p['init_checkpoint']}"
            else:
                if p["resume"]:
                    self.log.warn(f"resume: no checkpoint at {self.ckpt_path}; starting fresh")
                algo = algo_with_overrides(p["algorithm"], overrides)
                state, how = (
                    TrainingState.fresh(p["scenario"], algo, int(p["seed"])),
                    "fresh weights",
                )
            if overrides:
                how += f" ({' '.join(overrides)})"
        except (CheckpointError, ConfigError) as e:
            self.log.error(f"central_trainer: {e}")
            raise SystemExit(f"central_trainer: {e}") from None
        if state.scenario != p["scenario"]:
            raise SystemExit(
                f"central_trainer: checkpoint is for scenario {state.scenario!r}, "
                f"parameter scenario is {p['scenario']!r}"
            )
        return state, how

    def _make_publishers(self) -> None:
        from std_msgs.msg import String, UInt8MultiArray

        self.pub_weights = self.node.create_publisher(
            UInt8MultiArray, tc.TRAINER_WEIGHTS, qos.LATCHED_QOS
        )
        self.pub_spec = self.node.create_publisher(String, tc.TRAINER_ACTOR_SPEC, qos.LATCHED_QOS)
        self.pub_onnx = self.node.create_publisher(
            UInt8MultiArray, tc.TRAINER_POLICY_ONNX, qos.LATCHED_QOS
        )
        self.pub_metrics = self.node.create_publisher(
            String, tc.TRAINER_METRICS, qos.EVENTS_HISTORY_QOS
        )

    def stop_training(self, reason: str) -> None:
        """Log ``reason`` as an error and stop: no more updates, the node exits with an error."""
        if self.fatal is None:
            self.fatal = reason
            self.log.error(f"central_trainer: {reason}; stopping")

    def check_publishers(self) -> None:
        """Log when another node also publishes on /trainer/weights (agents would obey it
        unless they require signed blobs)."""
        n = self.node.count_publishers(tc.TRAINER_WEIGHTS)
        if n > 1 and n != self.weight_publishers:
            who = [
                f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                for i in self.node.get_publishers_info_by_topic(tc.TRAINER_WEIGHTS)
            ]
            self.log.error(
                f"{n} publishers on {tc.TRAINER_WEIGHTS} ({', '.join(who)}): another "
                "node publishes weights" + ("" if self.key else " and agents without a key obey it")
            )
        self.weight_publishers = n

    def report(self):
        """``/diagnostics``: (level, message, values) of the trainer."""
        c, r = self.state.counters, self.router
        return (
            OK if self.fatal is None else ERROR,
            self.fatal or f"policy version {self.actor.version} after {c.updates} updates",
            {
                "policy_version": self.actor.version,
                "updates": c.updates,
                "episodes_used": c.episodes,
                "env_steps": c.env_steps,
                "episodes_waiting": len(self.batch),
                "dropped": sum(r.dropped.values()),
                **{f"dropped_{why}": k for why, k in sorted(r.dropped.items())},
                "bad_input": r.bad_input,
                "rejected_unannounced": r.rejected_unannounced,
                "update_seconds_total": self.busy_s,
            },
        )

    # -- the loop ----------------------------------------------------------------------------
    def on_timer(self) -> None:
        if self.fatal is not None:
            return
        for ep in self.router.poll(self.listening_time()):
            if self.dump_dir is not None:
                self.dump(ep)
            self.batch.append(ep)
        n, limit = int(self.p["batch_episodes"]), int(self.p["max_updates"])
        if len(self.batch) >= n and (limit <= 0 or self.state.counters.updates < limit):
            t0 = time.monotonic()
            used, self.batch = self.batch[:n], self.batch[n:]
            self.update(used)
            self.busy_s += time.monotonic() - t0

    def listening_time(self) -> float:
        """The assembler's clock: monotonic time minus the time spent in updates, so records
        queued while an update ran are not counted late (their grace starts when they are read)."""
        return time.monotonic() - self.busy_s

    def dump(self, ep) -> None:
        """Write an assembled episode as .npz (atomically: readers never see a partial file)."""
        prefix = ep.world.strip("/").replace("/", "_") + "_" if ep.world else ""
        path = self.dump_dir / f"{prefix}episode_{ep.episode:06d}.npz"
        tmp = path.with_name(f".{path.name}.tmp")
        with open(tmp, "wb") as f:
            np.savez(
                f,
                obs=ep.obs,
                state=ep.state,
                avail=ep.avail,
                actions=ep.actions,
                needs_w=ep.needs_w,
                utilities=ep.utilities,
                extrinsic=ep.extrinsic,
                terminated=ep.terminated,
                versions=ep.versions,
                **({} if ep.behaviour_logp is None else {"behaviour_logp": ep.behaviour_logp}),
            )
        os.replace(tmp, path)

    def update(self, episodes: list[Episode]) -> None:
        """One learner update on ``episodes``, then checkpoint, new weights and metrics."""
        from ivrl_ros.learning.episodes import assembled_update_metrics, batch_from_episodes

        t0 = time.perf_counter()
        b = batch_from_episodes(episodes)
        losses = self.learner.update(b)
        dt = time.perf_counter() - t0
        counters = self.state.counters
        counters.add_update(b.env_steps, len(episodes))
        # what was acted more than max_policy_lag versions ago is now stale (counted like every drop)
        oldest = self.actor.version - self.max_lag
        self.router.set_min_version(oldest)
        keep = []
        for ep in self.batch:
            acted = int(ep.versions[ep.versions >= 0].min(initial=self.actor.version))
            if acted >= oldest:
                keep.append(ep)
            else:
                self.router.drop_stale(
                    ep,
                    f"stale: acted with policy version {acted} < {oldest}, waiting for the update",
                )
        self.batch = keep
        if counters.updates % max(1, int(self.p["checkpoint_every"])) == 0:
            self.save()
        self.publish_weights()
        router = self.router
        metrics = {
            "policy_version": self.actor.version,
            "updates": counters.updates,
            "episodes_used": counters.episodes,
            "env_steps": counters.env_steps,
            **assembled_update_metrics(
                b, episodes, self.actor.version, self.n, self.state.need_names, router.recent
            ),
            "dropped": router.dropped,
            "bad_input": router.bad_input,
            "rejected_unannounced": router.rejected_unannounced,
            "episodes_by_arena": {
                w or "/": sum(ep.world == w for ep in episodes) for w in self.worlds
            },
            "update_seconds": dt,
            "time": time.time(),
            **{f"loss_{k}": v for k, v in losses.items()},
        }
        self.pub_metrics.publish(tc.encode_json(metrics))
        self.log.info(
            f"update {counters.updates}: policy version {self.actor.version}, "
            f"win rate {metrics['win_rate']:.2f}, loss {losses.get('loss', 0):.3f}, "
            f"dropped {router.dropped}"
        )
        router.recent.clear()

    def save(self) -> None:
        self.state.save(self.ckpt_path, source="central_trainer")

    def publish_weights(self) -> None:
        from ivrl_ros.learning.training_state import actor_spec

        spec = actor_spec(self.actor)
        if self.key is not None:
            spec = tc.sign_json(spec, self.key)
        self.pub_spec.publish(tc.encode_json(spec))
        self.pub_weights.publish(
            tc.encode_blob(self.actor.weights_blob(self.key), self.actor.version)
        )
        self.pub_onnx.publish(tc.encode_blob(self.onnx_blob(), self.actor.version, "onnx_blob"))

    def onnx_blob(self) -> bytes:
        """The policy's ONNX export (for agents with backend onnx) in a frame with the weight
        blob's version and signature (``ivrl_ros.learning.deploy.blobs``)."""
        from ivrl_ros.learning.deploy import blobs
        from ivrl_ros.learning.deploy.onnx_export import export_actor

        return blobs.encode_frame(
            export_actor(self.actor), self.actor.version, self.key, blobs.ONNX_MAGIC
        )

    def spin(self, executor) -> None:
        """Spin until shutdown; exit with an error once training was stopped (a mismatch)."""
        while running() and self.fatal is None:
            executor.spin_once(timeout_sec=0.1)
        if self.fatal is not None:
            raise SystemExit(f"central_trainer: {self.fatal}")

    def destroy_node(self) -> None:
        self.node.destroy_node()


def main(argv=None) -> int:
    def extra(parser):
        parser.add_argument(
            "--resume",
            action="store_true",
            help="resume from checkpoint_path (same as -p resume:=true)",
        )

    return main_for(
        "central_trainer",
        __doc__.splitlines()[0],
        PARAMS,
        CentralTrainer,
        argv,
        extra=extra,
        spin=lambda trainer, executor: trainer.spin(executor),
    )


if __name__ == "__main__":
    raise SystemExit(main())
