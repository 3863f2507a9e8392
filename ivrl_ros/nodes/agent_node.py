"""agent_node: one robot's decentralised policy on ROS (run one process per robot, namespaced).

    python -m ivrl_ros.nodes.agent_node --ros-args -r __ns:=/ugv_0 -p checkpoint:=runs/x/checkpoint.pt

(with several arenas, robot ugv_0 of the arena in namespace /arena_1 runs in ``/arena_1/ugv_0``)

Subscribes to its ``obs`` ([episode, step, final, obs, avail]); for each new (episode, step) it
evaluates the policy's network step with n = 1 (``step``: the learning core's Actor, or its ONNX
export; the GRU hidden state is reset at a new episode), selects with the torch-free
``ivrl_ros.learning.selection`` (the same code for both backends) and publishes ``action``
[episode, step, action, policy_version], ``needs`` [episode, step, policy_version, w] and
``cmd_vel`` (Twist of the move action, zero otherwise).

Backends (``backend``): ``torch`` acts with ``ivrl_ros.learning.acting.Actor``: weights from
``checkpoint`` (.pt) if given, and hot-swapped from the trainer's latched ``/trainer/weights``
blob; without a checkpoint the actor is built from the latched ``/trainer/actor_spec``.
``onnx`` imports no torch at all and acts with ONNX Runtime
(``ivrl_ros.learning.deploy.onnx_policy``): the model from ``checkpoint`` (an .onnx file from
``ivrl_export``) if given, and hot-swapped from the trainer's latched ``/trainer/policy_onnx``.
Either blob is checked the same way (size cap, version range, sha256 over header and payload, and
with a ``weights_key_file`` an HMAC-SHA256: ``ivrl_ros.learning.deploy.blobs``); loading,
checking and swapping the policy is ``agent_policy``'s. The node subscribes to its observations
only once it has a policy, so the arena sees it as present only then. A bad blob, model or spec
is logged and the node keeps the policy it has (or keeps waiting for one).

A managed (lifecycle) node: ``configure`` loads the policy (the ``checkpoint`` file, else it
subscribes to the trainer's latched policy topics), ``activate`` starts acting (it reads its
observations once it has a policy), ``deactivate`` stops the robot (one zero Twist on
``cmd_vel``; nothing else is published while inactive, and it stops reading its observations,
so an arena sees it as absent), ``cleanup`` releases the policy, ``shutdown`` (also at exit)
stops the robot and releases it. With ``autostart`` (the default) it configures and activates
itself at start-up; with ``autostart:=false`` it waits, unconfigured, for transitions on the
standard services ``<node>/change_state`` and ``<node>/get_state`` (lifecycle_msgs). The
watchdog (``agent_health``) stops the robot on stale input in free-running mode; health goes to
``/diagnostics`` about once a second (``diagnostics``).

Robustness: every callback is guarded (an unexpected error is logged, the node keeps running);
observations follow the arena's episode numbering (an ``/arena/episode`` start resets the
(episode, step) clock, so no single message blinds the agent); gaps in an episode's step
sequence are counted and logged as lost observations; a second publisher on
``/trainer/weights`` is logged.
"""

from __future__ import annotations

import time

import numpy as np

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import diagnostics as diag
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.agent_health import AgentHealth
from ivrl_ros.nodes.agent_lifecycle import AgentLifecycle
from ivrl_ros.nodes.agent_policy import AgentPolicy
from ivrl_ros.nodes.cli import Param, declare, guarded, key_from, main_for

PARAMS = (
    Param("agent_index", -1, "index in the env's agent list (-1: from the namespace, e.g. /ugv_0)"),
    Param(
        "backend",
        "torch",
        "network evaluation: torch, or onnx (ONNX Runtime, no torch imported)",
        ("torch", "onnx"),
    ),
    Param(
        "checkpoint",
        "",
        "policy file to act from: a checkpoint .pt (backend torch) or an "
        "ivrl_export .onnx (backend onnx); empty: wait for the trainer's",
    ),
    Param("greedy", False, "argmax actions and mean needs weights instead of sampling"),
    Param(
        "mode", "lockstep", "lockstep (reliable per-step QoS) or free (sensor-data QoS)", tc.MODES
    ),
    Param("max_speed", 1.0, "cmd_vel speed (m/s) of a move action"),
    Param("seed", -1, "seed of the action sampler (-1: unseeded)"),
    Param("accept_older_weights", False, "also load weight blobs older than the current version"),
    Param(
        "autostart",
        True,
        "configure and activate at start-up (false: wait unconfigured for lifecycle "
        "transitions on <node>/change_state)",
    ),
    Param(
        "obs_timeout",
        1.0,
        "free mode: seconds without a fresh observation before the watchdog stops the "
        "robot (zero cmd_vel); 0: off (lockstep: always off, the arena waits for actions)",
    ),
    Param(
        "weights_key_file",
        "",
        "shared key file: accept only weights and actor specs signed "
        "with it (empty: $IVRL_WEIGHTS_KEY_FILE, else unsigned)",
    ),
)


class AgentNode(AgentLifecycle):
    """One robot's policy on ROS: a lifecycle node that decodes ``obs``, acts with the learning
    core's Actor (or its ONNX export) while active, and publishes."""

    def __init__(self, args=None):
        from geometry_msgs.msg import Twist
        from rclpy.lifecycle import LifecycleNode
        from std_msgs.msg import Float32MultiArray, Int32MultiArray, String

        self.node = node = LifecycleNode("agent")
        self.p = p = declare(node, PARAMS)
        self.log = node.get_logger()
        # namespace /<robot>, or /<world>/<robot> with several arenas (contract: worlds)
        self.world_ns, robot = tc.split_robot_namespace(node.get_namespace())
        self.robot = robot or "agent"
        self.qos = qos.step_qos(p["mode"])
        self.pub_action = node.create_publisher(Int32MultiArray, tc.ACTION, self.qos)
        self.pub_needs = node.create_publisher(Float32MultiArray, tc.NEEDS, self.qos)
        self.pub_cmd = node.create_publisher(Twist, tc.CMD_VEL, qos.VIZ_QOS)
        self.Twist = Twist
        self.Float32MultiArray = Float32MultiArray
        self.key = key_from(p["weights_key_file"])
        self.onnx = p["backend"] == "onnx"
        if not self.onnx:
            import torch

            torch.set_num_threads(1)  # one robot, one core: no intra-op thread pool fighting
        seed = int(p["seed"])
        self.rng = np.random.default_rng(seed if seed >= 0 else None)  # the action sampler
        self.arena_episode: int | None = None  # the arena's current episode (/arena/episode)
        self.lost = 0  # observations missing from a step sequence
        self.lost_episodes = 0  # episodes of which no observation arrived
        self.lost_new, self.lost_report_ns = 0, 0
        self.weight_publishers = 1
        # the policy acted with (policy.actor: an Actor, an OnnxPolicy, or None until one comes);
        # None while unconfigured
        self.policy: AgentPolicy | None = None
        self.policy_subs: list = []
        self.sub_weights = None
        self.configure_error = ""
        self.state = "unconfigured"  # the lifecycle state this node is in
        self.active = False
        self.h = None
        self.last = (-1, -1)  # (episode, step) of the last observation acted on
        self.sub_obs = None
        self.join_timer = None
        self.dead = False
        self.answer = None  # the last (action, needs) messages + mask, re-sent for a repeat
        self.health = AgentHealth(float(p["obs_timeout"]), p["mode"] == "free")
        g = lambda what, fn: guarded(self.log, f"{self.robot}: {what}", fn)
        self.g = g
        self.on_obs = g("observation callback", self.on_obs)
        self.sub_episode = node.create_subscription(
            String,
            tc.world_topic(self.world_ns, tc.ARENA_EPISODE),
            g("episode callback", self.on_episode),
            qos.EVENTS_QOS,
        )
        self.graph_timer = node.create_timer(2.0, g("graph check", self.check_publishers))
        if self.health.timeout > 0:
            self.watchdog_timer = node.create_timer(
                min(0.25, max(0.02, self.health.timeout / 4)), g("watchdog", self.watchdog)
            )
        self.diagnostics = diag.Diagnostics(node, self.robot, self.report)
        self.start_lifecycle(bool(p["autostart"]))

    # -- health ------------------------------------------------------------------------------
    def fresh(self) -> None:
        """A fresh observation: feeds the watchdog; says so when input returns after a trip."""
        gap = self.health.fresh(time.monotonic())
        if gap is not None:
            self.log.info(f"{self.robot}: observations back after {gap:.2f} s; acting again")

    def watchdog(self) -> None:
        """No fresh observation for ``obs_timeout`` s while acting: stop the robot, once."""
        if not self.active:
            return
        age = self.health.overdue(time.monotonic())
        if age is None:
            return
        self.stop_robot()
        self.log.warn(
            f"{self.robot}: no fresh observation for {age:.2f} s (obs_timeout "
            f"{self.health.timeout:g} s); robot stopped (zero cmd_vel), watchdog trip "
            f"{self.health.watchdog_trips}"
        )

    def report(self):
        """``/diagnostics``: (level, message, values) of this agent."""
        h, actor = self.health, self.policy and self.policy.actor
        if h.stale:
            level, message = diag.WARN, "stale input: watchdog stopped the robot"
        elif not self.active:
            level, message = diag.OK, f"{self.state}: not acting"
        elif actor is None:
            level, message = diag.OK, "active: waiting for a policy"
        else:
            level, message = diag.OK, "active: acting" if self.sub_obs else "active: joining"
        return (
            level,
            message,
            {
                "lifecycle_state": self.state,
                "backend": self.p["backend"],
                "mode": self.p["mode"],
                "policy_version": actor.version if actor is not None else "none",
                **h.values(time.monotonic()),
                "obs_lost": self.lost,
                "episodes_lost": self.lost_episodes,
            },
        )

    # -- policy ------------------------------------------------------------------------------
    def on_policy(self, source: str) -> None:
        """A first policy was taken (from ``source``): a fresh clock, then join the team."""
        self.h = self.zero_hidden()
        self.last = (-1, -1)
        self.maybe_join()

    def zero_hidden(self) -> np.ndarray:
        """The recurrent state at an episode's start: zeros (1, hidden)."""
        return np.zeros((1, self.policy.actor.hidden_dim), np.float32)

    def maybe_join(self) -> None:
        """Subscribe to observations once active with a policy and a reader of our actions.

        Matching is per direction: waiting until our action writer has matched the arena's
        reader means the first answer is not lost; the arena in turn waits for our obs reader.
        """
        if self.sub_obs is not None or not self.active or not (self.policy and self.policy.actor):
            return
        if self.pub_action.get_subscription_count() == 0:
            if self.join_timer is None:
                self.join_timer = self.node.create_timer(0.05, self.maybe_join)
            return
        if self.join_timer is not None:
            self.join_timer.cancel()
            self.node.destroy_timer(self.join_timer)
            self.join_timer = None
        self.sub_obs = self.node.create_subscription(
            self.Float32MultiArray, tc.OBS, self.on_obs, self.qos
        )
        self.log.info(f"{self.robot}: acting on {self.node.resolve_topic_name(tc.OBS)}")

    def on_episode(self, msg) -> None:
        """The arena's episode events: a start of episode e resets the (episode, step) clock
        to (e, -1) unless step 0 of e was already answered, so an observation with a forged
        huge episode or step blinds the agent at most until the next episode."""
        try:  # with a key, only the arena's signed events count
            ev = tc.decode_episode_event(msg, self.key)
        except tc.ContractError as err:
            self.log.error(f"{self.robot}: rejected {err}")
            return
        if ev["event"] != "start":
            return
        e = ev["episode"]
        self.arena_episode = e
        if self.last != (e, 0):
            if self.last[0] > e or self.last[1] > 0 and self.last[0] == e:
                self.log.warn(
                    f"{self.robot}: arena started episode {e}; resetting from "
                    f"episode {self.last[0]} step {self.last[1]}"
                )
            self.last, self.answer, self.dead = (e, -1), None, False
            if self.policy is not None and self.policy.actor is not None:
                self.h = self.zero_hidden()

    def report_lost(self) -> None:
        """Log the observations lost since the last report (at most once a second; the graph
        timer flushes the rest), with the running totals."""
        if self.lost_new:
            self.log.warn(
                f"{self.robot}: observations lost (a full queue or the network): "
                f"{self.lost} steps inside episodes and {self.lost_episodes} whole "
                f"episode(s) so far; last at episode {self.last[0]}"
            )
        self.lost_new = 0
        self.lost_report_ns = self.node.get_clock().now().nanoseconds + 1_000_000_000

    def check_publishers(self) -> None:
        """Flush the loss report; log when more than one node publishes the policy
        (/trainer/weights, or /trainer/policy_onnx with backend onnx: an impostor, or a second
        trainer): without a weights key, any of them is obeyed."""
        self.report_lost()
        if self.sub_weights is None:  # unconfigured
            return
        n = self.sub_weights.get_publisher_count()
        if n > 1 and n != self.weight_publishers:
            who = [
                f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                for i in self.node.get_publishers_info_by_topic(self.weights_topic)
            ]
            self.log.error(
                f"{self.robot}: {n} publishers on {self.weights_topic} ({', '.join(who)})"
                f"; {'only blobs signed with the key are loaded' if self.key else 'any of them is obeyed (no weights_key_file)'}"
            )
        self.weight_publishers = n

    # -- acting ------------------------------------------------------------------------------
    def on_obs(self, msg) -> None:
        """Act on a new observation (answer a repeated one again; reject bad or old ones)."""
        if not self.active or self.policy is None or self.policy.actor is None:
            return  # a message queued before deactivation or cleanup
        t0, actor, h = time.perf_counter(), self.policy.actor, self.health
        try:
            rec = tc.decode_obs(msg, actor.obs_dim, actor.n_actions)
            limit = int(actor.env_info.get("episode_limit") or 0)
            if limit and rec.step > limit:
                raise tc.ContractError(
                    f"observation for episode {rec.episode} step {rec.step}: "
                    f"beyond the episode limit {limit}"
                )
            # (the next episode's first observation may overtake its start event)
            if self.arena_episode is not None and rec.episode > self.arena_episode + 1:
                raise tc.ContractError(
                    f"observation for episode {rec.episode} step {rec.step}: "
                    f"ahead of the arena's episode {self.arena_episode}"
                )
        except tc.ContractError as e:
            h.rejected += 1
            self.log.error(f"{self.robot}: rejected {e}")
            return
        if rec.final:
            self.fresh()
            return
        key = (rec.episode, rec.step)
        if key == self.last:
            # the arena re-sent this step (it did not get our answer): answer again, same action
            if self.answer is not None and not np.array_equal(self.answer[2], rec.avail):
                h.rejected += 1
                self.log.error(
                    f"{self.robot}: rejected observation for episode {rec.episode} "
                    f"step {rec.step}: repeated with a different avail mask"
                )
                return
            self.fresh()
            for pub, m in zip((self.pub_action, self.pub_needs), (self.answer or ())[:2]):
                pub.publish(m)
            return
        if key <= self.last:
            h.rejected += 1
            h.stale_obs += 1
            self.log.error(
                f"{self.robot}: rejected observation for episode {rec.episode} step "
                f"{rec.step}: not newer than episode {self.last[0]} step {self.last[1]}"
            )
            return
        self.fresh()
        # lost observations: a gap in an episode's steps (from step 0 of the next episode)
        first = (rec.episode == self.last[0] + 1 and self.last[0] >= 0) or (
            rec.episode == self.last[0] and self.last[1] < 0
        )
        gap = rec.step - (0 if first or rec.episode != self.last[0] else self.last[1] + 1)
        if gap > 0 and (first or rec.episode == self.last[0]):
            self.lost += gap
            self.lost_new += gap
        elif rec.episode > self.last[0] + 1 and self.last[0] >= 0 and self.last[1] >= 0:
            self.lost_episodes += rec.episode - self.last[0] - 1  # whole episodes never seen
            self.lost_new += 1
        if self.lost_new and self.node.get_clock().now().nanoseconds > self.lost_report_ns:
            self.report_lost()
        if rec.episode != self.last[0]:
            self.h = self.zero_hidden()  # a new episode: reset the GRU state
        if not rec.avail[1:].any():
            # dead: the no-op is the only action and nobody waits for it; stop the base once
            if self.last[0] != rec.episode or not self.dead:
                self.stop_robot()
            self.dead, self.last, self.answer = True, key, None
            return
        self.dead = False
        # the network step of either backend, then the one selection code for both
        from ivrl_ros.learning.selection import (
            PolicyOutputError,
            behaviour_log_prob,
            check_outputs,
            select,
        )

        avail = rec.avail[None].astype(np.float32)
        try:
            out = actor.step(rec.obs[None], avail, self.policy.ids, self.h)
            a, w = select(out, bool(self.p["greedy"]), self.rng)
            check_outputs(a, w, avail, out.hidden)
            logp = float(behaviour_log_prob(out, a, bool(self.p["greedy"]))[0])
        except PolicyOutputError as e:
            h.policy_errors += 1
            self.log.error(
                f"{self.robot}: policy output for episode {rec.episode} step "
                f"{rec.step} unusable: {e}; not answered"
            )
            return
        self.h, self.last = out.hidden, key
        action = int(a[0])
        self.answer = (
            tc.encode_action(rec.episode, rec.step, action, actor.version),
            tc.encode_needs(rec.episode, rec.step, actor.version, w[0], logp),
            rec.avail,
        )
        self.pub_action.publish(self.answer[0])
        qos.publish_if_read(self.pub_needs, lambda: self.answer[1])
        qos.publish_if_read(self.pub_cmd, lambda: self.twist(action))
        h.acted(time.perf_counter() - t0)

    def twist(self, action: int):
        """``cmd_vel`` of ``action``: ``max_speed`` along its compass direction, else zero."""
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
    """``agent_node`` executable."""
    return main_for("agent_node", __doc__.splitlines()[0], PARAMS, AgentNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
