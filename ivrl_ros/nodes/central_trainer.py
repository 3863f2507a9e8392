"""central_trainer: the centralised IVDAC update over the ROS graph (CTDE).

Subscribes to every robot's ``obs``, ``action``, ``needs`` and ``utility`` and to the arena's
``/arena/state``, ``/arena/step``, ``/arena/episode`` and ``/arena/info``; joins them into exact
multi-agent episodes by (episode, step) (``assembler``), drops incomplete, fallback or
stale-version episodes (counted and logged), and once it holds ``batch_episodes`` complete
episodes runs one update of the learning core's learner (IVDAC-mix / IVDAC-sum / VDAC, chosen by
``algorithm``). After each update it writes an atomic checkpoint, then publishes the new weights
on ``/trainer/weights`` (reliable, transient_local, depth 1; blob with version + sha256) and a
JSON line on ``/trainer/metrics``. ``--resume`` (or ``resume:=true``) continues from
``checkpoint_path``; ``init_checkpoint`` warm-starts from a fast-trainer checkpoint.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes.assembler import EpisodeAssembler, to_batch
from ivrl_ros.nodes.cli import Param, declare, main_for

PARAMS = (
    Param("scenario", "heterogeneous_melee", "sim scenario the arena runs (checked against /arena/info)"),
    Param("algorithm", "ivdac_mix", "config/algorithms/<name>.yaml or a path (ivdac_mix, ivdac_sum, vdac_mix, ...)"),
    Param("batch_episodes", 8, "complete episodes per update"),
    Param("max_policy_lag", 0, "accept episodes acted by policies this many versions old"),
    Param("checkpoint_path", "runs/ros/checkpoint.pt", "atomic checkpoint written after updates"),
    Param("checkpoint_every", 1, "write the checkpoint every N updates"),
    Param("resume", False, "resume from checkpoint_path (weights, optimiser, version, counters)"),
    Param("init_checkpoint", "", "warm-start weights from this (e.g. fast-trainer) checkpoint"),
    Param("seed", 0, "torch seed of fresh weights"),
    Param("mode", "lockstep", "lockstep (reliable per-step QoS) or free (sensor-data QoS)"),
    Param("grace_seconds", 3.0, "wait this long after an episode's end for its last records"),
    Param("max_updates", 0, "stop updating after this many updates (0 = unlimited)"),
    Param("episode_dump_dir", "", "write every assembled episode as .npz here (debugging/tests)"),
    Param("torch_threads", 1, "torch intra-op threads"),
)


def fresh_actor(scenario: str, algorithm: str = "ivdac_mix", seed: int = 0, version: int = 0):
    """A new Actor for ``scenario`` with ``algorithm``'s config (and its env_info + preset)."""
    import torch
    import sim
    from ivrl_ros.learning.acting import Actor, needs_preset_for
    from ivrl_ros.learning.config import algo_from_dict, load_algo
    cfg = algo_from_dict(load_algo(algorithm))
    env = sim.make_env(scenario, seed=0)
    env_info = dict(env.get_env_info(), scenario=scenario)
    env.close()
    preset = needs_preset_for(cfg, scenario, env_info["need_names"])
    torch.manual_seed(seed)
    actor = Actor(cfg, env_info, preset)
    actor.version = version
    return actor


def checkpoint_data(actor, learner=None, counters: dict | None = None) -> dict:
    """The checkpoint dict (learning.checkpoint layout) of an actor (+ learner for training)."""
    from ivrl_ros.learning.config import to_dict
    return {"policy_version": actor.version, "algo": to_dict(actor.config),
            "env_info": _jsonable(actor.env_info), "needs_preset": actor.needs_preset,
            "actor": actor.state_dict(),
            "learner": None if learner is None else learner.state_dict(),
            "optimizer": None if learner is None else learner.optimizer.state_dict(),
            "train_state": dict(counters or {}, source="central_trainer")}


def actor_spec(actor) -> dict:
    """What an agent needs to build an Actor skeleton before loading a weight blob."""
    from ivrl_ros.learning.config import to_dict
    return {"algo": to_dict(actor.config), "env_info": _jsonable(actor.env_info),
            "needs_preset": actor.needs_preset, "policy_version": actor.version}


class CentralTrainer:
    def __init__(self, args=None):
        import torch
        from rclpy.node import Node
        from std_msgs.msg import Float32MultiArray, Int32MultiArray, String, UInt8MultiArray
        import sim
        from ivrl_ros.learning import checkpoint as ckpt
        from ivrl_ros.learning.acting import Actor, needs_preset_for
        from ivrl_ros.learning.config import algo_from_dict, load_algo, to_dict
        from ivrl_ros.learning.learner import make_learner

        self.node = node = Node("central_trainer")
        self.p = p = declare(node, PARAMS)
        if args is not None and getattr(args, "resume", False):
            p["resume"] = True
        if p["mode"] not in tc.MODES:
            raise SystemExit(f"central_trainer: mode must be one of {tc.MODES}, got {p['mode']!r}")
        self.log = node.get_logger()
        self.ckpt = ckpt
        torch.set_num_threads(int(p["torch_threads"]))
        torch.manual_seed(int(p["seed"]))
        self.ckpt_path = Path(p["checkpoint_path"])
        self.counters = {"updates": 0, "episodes_used": 0, "env_steps": 0}

        source = "fresh weights"
        data = None
        try:
            if p["resume"]:
                if self.ckpt_path.exists():
                    data = ckpt.load_checkpoint(self.ckpt_path)
                    source = f"resumed {self.ckpt_path}"
                else:
                    self.log.warn(f"resume: no checkpoint at {self.ckpt_path}; starting fresh")
            if data is None and p["init_checkpoint"]:
                data = ckpt.load_checkpoint(p["init_checkpoint"])
                source = f"warm start {p['init_checkpoint']}"
        except ckpt.CheckpointError as e:
            self.log.error(f"central_trainer: {e}")
            raise SystemExit(f"central_trainer: {e}") from None
        if data is not None:
            cfg = algo_from_dict(dict(data["algo"]))
            env_info = dict(data["env_info"])
            scenario = env_info.get("scenario", p["scenario"])
            if scenario != p["scenario"]:
                raise SystemExit(f"central_trainer: checkpoint is for scenario {scenario!r}, "
                                 f"parameter scenario is {p['scenario']!r}")
            preset = data.get("needs_preset")
        else:
            cfg = algo_from_dict(load_algo(p["algorithm"]))
            env = sim.make_env(p["scenario"], seed=0)
            env_info = dict(env.get_env_info())
            env.close()
            env_info["scenario"] = p["scenario"]
            preset = needs_preset_for(cfg, p["scenario"], env_info["need_names"])
        self.cfg, self.env_info, self.preset = cfg, env_info, preset
        self.actor = Actor(cfg, env_info, preset)
        self.learner = make_learner(self.actor, env_info, cfg)
        if data is not None:
            self.actor.load_state_dict(data["actor"])
            self.actor.version = int(data.get("policy_version", 0))
            if data.get("learner") is not None:
                self.learner.load_state_dict(data["learner"])
            if data.get("optimizer") is not None and (p["resume"] or p["init_checkpoint"]):
                try:
                    self.learner.optimizer.load_state_dict(data["optimizer"])
                except (ValueError, KeyError) as e:
                    self.log.warn(f"optimiser state not loaded ({e}); starting it fresh")
            ts = data.get("train_state") or {}
            if p["resume"]:
                for k in self.counters:
                    self.counters[k] = int(ts.get(k, self.counters[k]))
        self.to_dict = to_dict

        info = env_info
        self.names = list(info["agent_names"])
        self.n = int(info["n_agents"])
        self.asm = EpisodeAssembler(self.n, int(info["obs_shape"]), int(info["n_actions"]),
                                    int(info["state_shape"]), int(info["n_needs"]),
                                    float(p["grace_seconds"]))
        self.asm.min_version = self.actor.version - int(p["max_policy_lag"])
        self.batch: list = []
        self.recent: list[dict] = []   # arena episode-end events since the last update
        self.bad_input = 0

        qos = tc.step_qos(p["mode"])
        self.pub_weights = node.create_publisher(UInt8MultiArray, tc.TRAINER_WEIGHTS,
                                                 tc.LATCHED_QOS)
        self.pub_spec = node.create_publisher(String, tc.TRAINER_ACTOR_SPEC, tc.LATCHED_QOS)
        self.pub_metrics = node.create_publisher(String, tc.TRAINER_METRICS, tc.EVENTS_QOS)
        F, I = Float32MultiArray, Int32MultiArray
        d, A, K, S = (int(info["obs_shape"]), int(info["n_actions"]), int(info["n_needs"]),
                      int(info["state_shape"]))
        self.subs = []
        for i, r in enumerate(self.names):
            self._sub(F, tc.robot_topic(r, tc.OBS), qos,
                      lambda m, i=i: self.asm.add_obs(i, tc.decode_obs(m, d, A), time.monotonic()))
            self._sub(I, tc.robot_topic(r, tc.ACTION), qos,
                      lambda m, i=i: self.asm.add_action(i, tc.decode_action(m), time.monotonic()))
            self._sub(F, tc.robot_topic(r, tc.NEEDS), qos,
                      lambda m, i=i: self.asm.add_needs(i, tc.decode_needs(m, K), time.monotonic()))
            self._sub(F, tc.robot_topic(r, tc.UTILITY), qos,
                      lambda m, i=i: self.asm.add_utility(i, tc.decode_utility(m, K),
                                                          time.monotonic()))
        self._sub(F, tc.ARENA_STATE, qos,
                  lambda m: self.asm.add_state(tc.decode_state(m, S), time.monotonic()))
        self._sub(F, tc.ARENA_STEP, qos,
                  lambda m: self.asm.add_step(tc.decode_step(m, self.n), time.monotonic()))
        self._sub(String, tc.ARENA_EPISODE, tc.EVENTS_QOS, self.on_episode)
        self._sub(String, tc.ARENA_INFO, tc.LATCHED_QOS, self.on_info)
        self.timer = node.create_timer(0.1, self.on_timer)
        self.dump_dir = Path(p["episode_dump_dir"]) if p["episode_dump_dir"] else None
        if self.dump_dir is not None:
            self.dump_dir.mkdir(parents=True, exist_ok=True)
        self.publish_weights()
        self.log.info(f"central_trainer: {cfg.name} ({cfg.learner}/{cfg.mixer}, needs {cfg.needs}) "
                      f"on {p['scenario']}, {source}, policy version {self.actor.version}")

    def _sub(self, msg_type, topic, qos, handler):
        def cb(msg):
            try:
                handler(msg)
            except tc.ContractError as e:
                self.bad_input += 1
                self.log.error(f"rejected message on {topic}: {e}")
        self.subs.append(self.node.create_subscription(msg_type, topic, cb, qos))

    # -- inputs ------------------------------------------------------------------------------
    def on_info(self, msg) -> None:
        info = tc.decode_json(msg, "arena info")
        arena_env = info.get("env_info", {})
        problems = [f"{k}: arena {arena_env.get(k)!r} vs trainer {self.env_info.get(k)!r}"
                    for k in ("n_agents", "obs_shape", "state_shape", "n_actions", "n_needs",
                              "agent_names") if arena_env.get(k) != self.env_info.get(k)]
        if info.get("scenario") != self.p["scenario"]:
            problems.insert(0, f"scenario: arena {info.get('scenario')!r} vs trainer "
                               f"{self.p['scenario']!r}")
        if problems:
            self.log.error("arena does not match the trainer's env: " + "; ".join(problems))
        if info.get("mode") != self.p["mode"]:
            self.log.warn(f"arena mode {info.get('mode')!r}, trainer mode {self.p['mode']!r}")

    def on_episode(self, msg) -> None:
        ev = tc.decode_json(msg, "episode event")
        if ev.get("event") == "end":
            self.recent.append(ev)

    # -- the loop ----------------------------------------------------------------------------
    def on_timer(self) -> None:
        episodes, drops = self.asm.poll(time.monotonic())
        for e, why in drops:
            self.log.warn(f"dropped episode {e} ({why}); dropped so far: {dict(self.asm.dropped)}")
        for ep in episodes:
            if self.dump_dir is not None:
                self.dump(ep)
            self.batch.append(ep)
        limit = int(self.p["max_updates"])
        if len(self.batch) >= int(self.p["batch_episodes"]) and \
                (limit <= 0 or self.counters["updates"] < limit):
            self.update(self.batch[: int(self.p["batch_episodes"])])
            self.batch = self.batch[int(self.p["batch_episodes"]):]

    def dump(self, ep) -> None:
        """Write an assembled episode as .npz (atomically: readers never see a partial file)."""
        path = self.dump_dir / f"episode_{ep.episode:06d}.npz"
        tmp = path.with_name(f".{path.name}.tmp")
        with open(tmp, "wb") as f:
            np.savez(f, obs=ep.obs, state=ep.state, avail=ep.avail, actions=ep.actions,
                     needs_w=ep.needs_w, utilities=ep.utilities, extrinsic=ep.extrinsic,
                     terminated=ep.terminated, versions=ep.versions)
        os.replace(tmp, path)

    def update(self, episodes) -> None:
        t0 = time.perf_counter()
        b = to_batch(episodes)
        stats = self.learner.update(b)
        dt = time.perf_counter() - t0
        self.counters["updates"] += 1
        self.counters["episodes_used"] += len(episodes)
        self.counters["env_steps"] += b.env_steps
        # on-policy: what was acted with older weights is now stale
        self.batch = [ep for ep in self.batch
                      if ep.versions[ep.versions >= 0].min(initial=self.actor.version)
                      >= self.actor.version - int(self.p["max_policy_lag"])]
        self.asm.min_version = self.actor.version - int(self.p["max_policy_lag"])
        if self.counters["updates"] % max(1, int(self.p["checkpoint_every"])) == 0:
            self.save()
        self.publish_weights()
        alive = (b.avail[:, :-1, :, 1:].sum(-1) > 0).float() * b.mask[..., None]
        wmean = ((b.needs_w * alive[..., None]).sum((0, 1, 2)) / alive.sum().clamp_min(1)).tolist()
        won = [bool(ep.battle_won) for ep in episodes]
        metrics = {
            "policy_version": self.actor.version, **self.counters,
            "win_rate": float(np.mean(won)), "ext_return": float(b.extrinsic.sum(1).mean()),
            "ep_len": float(b.mask.sum(1).mean()),
            "needs_w": dict(zip(self.env_info["need_names"], wmean)),
            "arena_episodes": len(self.recent),  # every episode the arena ended since the last update
            "arena_win_rate": (float(np.mean([bool(e.get("battle_won")) for e in self.recent]))
                               if self.recent else None),
            "dropped": dict(self.asm.dropped), "bad_input": self.bad_input,
            "update_seconds": dt, "time": time.time(),
            **{f"loss_{k}": v for k, v in stats.items()}}
        self.pub_metrics.publish(tc.encode_json(metrics))
        self.log.info(f"update {self.counters['updates']}: policy version {self.actor.version}, "
                      f"win rate {metrics['win_rate']:.2f}, loss {stats.get('loss', 0):.3f}, "
                      f"dropped {dict(self.asm.dropped)}")
        self.recent.clear()

    def save(self) -> None:
        self.ckpt.save_checkpoint(self.ckpt_path,
                                  checkpoint_data(self.actor, self.learner, self.counters))

    def publish_weights(self) -> None:
        self.pub_spec.publish(tc.encode_json(actor_spec(self.actor)))
        self.pub_weights.publish(tc.encode_blob(self.actor.weights_blob(), self.actor.version))

    def destroy_node(self) -> None:
        self.node.destroy_node()


def _jsonable(d):
    if isinstance(d, dict):
        return {k: _jsonable(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_jsonable(v) for v in d]
    if isinstance(d, np.ndarray):
        return d.tolist()
    if isinstance(d, np.generic):
        return d.item()
    return d


def main(argv=None) -> int:
    def extra(parser):
        parser.add_argument("--resume", action="store_true",
                            help="resume from checkpoint_path (same as -p resume:=true)")
    return main_for("central_trainer", __doc__.splitlines()[0], PARAMS, CentralTrainer, argv,
                    extra=extra)


if __name__ == "__main__":
    raise SystemExit(main())
