"""agent_node: one robot's decentralised policy on ROS (run one process per robot, namespaced).

    python -m ivrl_ros.nodes.agent_node --ros-args -r __ns:=/ugv_0 -p checkpoint:=runs/x/checkpoint.pt

Subscribes to its ``obs`` ([episode, step, final, obs, avail]); for each new (episode, step) it runs
``ivrl_ros.learning.acting.Actor.act`` with n = 1 (the fast trainer's code; the GRU hidden state is
reset at a new episode) and publishes ``action`` [episode, step, action, policy_version], ``needs``
[episode, step, policy_version, w] and ``cmd_vel`` (Twist of the move action, zero otherwise).

Weights: from ``checkpoint`` if given, and hot-swapped from the trainer's latched
``/trainer/weights`` blob (version + sha256 checked by the learning checkpoint code). Without a
checkpoint the actor is built from the latched ``/trainer/actor_spec``; the node subscribes to its
observations only once it has a policy, so the arena sees it as present only then.
"""
from __future__ import annotations

import numpy as np

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes.cli import Param, declare, main_for

PARAMS = (
    Param("agent_index", -1, "index in the env's agent list (-1: from the namespace, e.g. /ugv_0)"),
    Param("checkpoint", "", "checkpoint file to act from (empty: wait for the trainer's weights)"),
    Param("greedy", False, "argmax actions and mean needs weights instead of sampling"),
    Param("mode", "lockstep", "lockstep (reliable per-step QoS) or free (sensor-data QoS)"),
    Param("max_speed", 1.0, "cmd_vel speed (m/s) of a move action"),
    Param("seed", -1, "seed of the action sampler (-1: unseeded)"),
    Param("accept_older_weights", False, "also load weight blobs older than the current version"),
)


class AgentNode:
    def __init__(self, args=None):
        from rclpy.node import Node
        from geometry_msgs.msg import Twist
        from std_msgs.msg import Float32MultiArray, Int32MultiArray, String, UInt8MultiArray

        import torch
        torch.set_num_threads(1)  # one robot, one core: no intra-op thread pool fighting
        self.torch = torch
        self.node = node = Node("agent")
        self.p = p = declare(node, PARAMS)
        if p["mode"] not in tc.MODES:
            raise SystemExit(f"agent: mode must be one of {tc.MODES}, got {p['mode']!r}")
        self.log = node.get_logger()
        self.robot = node.get_namespace().strip("/") or "agent"
        self.qos = tc.step_qos(p["mode"])
        self.pub_action = node.create_publisher(Int32MultiArray, tc.ACTION, self.qos)
        self.pub_needs = node.create_publisher(Float32MultiArray, tc.NEEDS, self.qos)
        self.pub_cmd = node.create_publisher(Twist, tc.CMD_VEL, tc.VIZ_QOS)
        self.Twist = Twist
        self.Float32MultiArray = Float32MultiArray
        self.actor = None
        self.agent_id = -1
        self.pending_blob: bytes | None = None  # weights that came before the actor spec
        self.spec_actor = None  # actor built from the spec, waiting for its first blob
        self.h = None
        self.last = (-1, -1)  # (episode, step) of the last observation acted on
        self.sub_obs = None
        self.join_timer = None
        self.dead = False
        self.answer = None  # the last (action, needs) messages, re-sent for a repeated obs
        self.acted = 0
        self.rejected = 0
        if p["checkpoint"]:
            from ivrl_ros.learning import checkpoint as ckpt
            from ivrl_ros.learning.acting import Actor
            try:
                actor = Actor.from_checkpoint(p["checkpoint"])
            except ckpt.CheckpointError as e:
                self.log.error(f"{self.robot}: cannot act from checkpoint: {e}")
                raise SystemExit(f"agent: {e}") from None
            self.set_actor(actor, f"checkpoint {p['checkpoint']}")
        self.sub_spec = node.create_subscription(String, tc.TRAINER_ACTOR_SPEC, self.on_spec,
                                                 tc.LATCHED_QOS)
        self.sub_weights = node.create_subscription(UInt8MultiArray, tc.TRAINER_WEIGHTS,
                                                    self.on_weights, tc.LATCHED_QOS)
        if self.actor is None:
            self.log.info(f"{self.robot}: no checkpoint; waiting for {tc.TRAINER_ACTOR_SPEC} and "
                          f"{tc.TRAINER_WEIGHTS}")

    # -- policy ------------------------------------------------------------------------------
    def set_actor(self, actor, source: str) -> None:
        names = list(actor.env_info.get("agent_names") or [])
        idx = int(self.p["agent_index"])
        if idx < 0:
            if self.robot not in names:
                raise SystemExit(f"agent: namespace /{self.robot} is not one of the env's agents "
                                 f"{names}; set agent_index or the namespace")
            idx = names.index(self.robot)
        if not 0 <= idx < actor.n_agents:
            raise SystemExit(f"agent: agent_index {idx} out of range 0..{actor.n_agents - 1}")
        self.actor, self.agent_id = actor, idx
        self.ids = self.torch.tensor([idx], dtype=self.torch.long)
        self.h = actor.initial_hidden(1)
        self.last = (-1, -1)
        # warm up torch (first calls allocate and dispatch slowly) before joining the team
        for _ in range(3):
            actor.act(np.zeros((1, actor.obs_dim), np.float32), np.ones((1, actor.n_actions)),
                      [idx], self.h)
        if int(self.p["seed"]) >= 0:
            actor.seed(int(self.p["seed"]))
        self.log.info(f"{self.robot}: policy version {actor.version} from {source} "
                      f"(agent index {idx})")
        self.maybe_join()

    def maybe_join(self) -> None:
        """Subscribe to observations once there is a policy and a reader of our actions.

        Matching is per direction: waiting until our action writer has matched the arena's
        reader means the first answer is not lost; the arena in turn waits for our obs reader.
        """
        if self.sub_obs is not None or self.actor is None:
            return
        if self.pub_action.get_subscription_count() == 0:
            if self.join_timer is None:
                self.join_timer = self.node.create_timer(0.05, self.maybe_join)
            return
        if self.join_timer is not None:
            self.join_timer.cancel()
            self.node.destroy_timer(self.join_timer)
            self.join_timer = None
        self.sub_obs = self.node.create_subscription(self.Float32MultiArray, tc.OBS,
                                                     self.on_obs, self.qos)
        self.log.info(f"{self.robot}: acting on {self.node.resolve_topic_name(tc.OBS)}")

    def on_spec(self, msg) -> None:
        if self.actor is not None:
            return
        from ivrl_ros.learning.acting import Actor
        try:
            spec = tc.decode_json(msg, "actor spec")
            actor = Actor(spec["algo"], spec["env_info"], spec.get("needs_preset"))
        except (tc.ContractError, KeyError, TypeError, ValueError) as e:
            self.log.error(f"{self.robot}: bad actor spec on {tc.TRAINER_ACTOR_SPEC}: {e}")
            return
        if self.pending_blob is None:
            self.spec_actor = actor
            return
        blob, self.pending_blob = self.pending_blob, None
        self.load_blob(actor, blob, fresh=True)

    def on_weights(self, msg) -> None:
        blob = tc.decode_blob(msg)
        if self.actor is None:
            actor = self.spec_actor
            if actor is None:
                self.pending_blob = blob
                return
            self.load_blob(actor, blob, fresh=True)
            return
        self.load_blob(self.actor, blob, fresh=False)

    def load_blob(self, actor, blob: bytes, fresh: bool) -> None:
        from ivrl_ros.learning import checkpoint as ckpt
        try:
            version = ckpt.blob_version(blob)
            if not fresh and version < actor.version and not self.p["accept_older_weights"]:
                self.log.warn(f"{self.robot}: ignoring weights version {version}, older than the "
                              f"current {actor.version}")
                return
            actor.load_weights_blob(blob)
        except ckpt.WeightBlobError as e:
            self.log.error(f"{self.robot}: rejected weight blob ({len(blob)} bytes): {e}")
            return
        if fresh:
            self.set_actor(actor, tc.TRAINER_WEIGHTS)
        else:
            self.log.info(f"{self.robot}: hot-swapped to policy version {actor.version}")

    # -- acting ------------------------------------------------------------------------------
    def on_obs(self, msg) -> None:
        actor = self.actor
        try:
            rec = tc.decode_obs(msg, actor.obs_dim, actor.n_actions)
        except tc.ContractError as e:
            self.rejected += 1
            self.log.error(f"{self.robot}: rejected {e}")
            return
        if rec.final:
            return
        key = (rec.episode, rec.step)
        if key == self.last:
            # the arena re-sent this step (it did not get our answer): answer again, same action
            for pub, m in zip((self.pub_action, self.pub_needs), self.answer or ()):
                pub.publish(m)
            return
        if key <= self.last:
            self.rejected += 1
            self.log.error(f"{self.robot}: rejected observation for episode {rec.episode} step "
                           f"{rec.step}: not newer than episode {self.last[0]} step {self.last[1]}")
            return
        if rec.episode != self.last[0]:
            self.h = actor.initial_hidden(1)  # a new episode: reset the GRU state
        if not rec.avail[1:].any():
            # dead: the no-op is the only action and nobody waits for it; stop the base once
            if self.last[0] != rec.episode or not self.dead:
                self.pub_cmd.publish(self.Twist())
            self.dead, self.last, self.answer = True, key, None
            return
        self.dead = False
        # Actor.act_torch is the fast trainer's batched hot path (Actor.act minus its input
        # checks, which decode_obs already made): the same networks and preprocessing, n = 1
        with self.torch.inference_mode():
            a, w, h = actor.act_torch(self.torch.from_numpy(rec.obs[None].copy()),
                                      self.torch.from_numpy(rec.avail[None].astype(np.float32)),
                                      self.ids, self.h, bool(self.p["greedy"]))
        self.h, self.last = h, key
        action = int(a[0])
        w = w.numpy()
        self.answer = (tc.encode_action(rec.episode, rec.step, action, actor.version),
                       tc.encode_needs(rec.episode, rec.step, actor.version, w[0]))
        self.pub_action.publish(self.answer[0])
        tc.publish_if_read(self.pub_needs, lambda: self.answer[1])
        tc.publish_if_read(self.pub_cmd, lambda: self.twist(action))
        self.acted += 1

    def twist(self, action: int):
        import sim
        t = self.Twist()
        d = sim.move_direction(action)
        if d is not None:
            speed = float(self.p["max_speed"])
            t.linear.x, t.linear.y = float(d[0]) * speed, float(d[1]) * speed
        return t

    def destroy_node(self) -> None:
        self.node.destroy_node()


def main(argv=None) -> int:
    return main_for("agent_node", __doc__.splitlines()[0], PARAMS, AgentNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
