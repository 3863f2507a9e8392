"""arena_node: a ``sim`` scenario on the ROS graph.

Each step it publishes, per robot, ``obs`` ([episode, step, final, obs, avail]) and, after the
step, ``utility``; for the team ``/arena/state``, ``/arena/step`` (reward, flags, the actions it
applied and which were fallbacks), ``/arena/episode`` events, ``/clock`` (sim time), each robot's
``odom`` and ``/arena/markers``. Actions come from each robot's ``action`` topic. While
``/arena/markers`` has a reader, the arena also reads each robot's ``needs`` and draws them
(``world``: a needs bar chart per robot, with a legend). The visual topics are ``arena_viz``'s;
what the arena sees of its peers (agents present, trainer, recorder, a second publisher on a
robot's action topic) is ``arena_graph``'s.

Several arenas on one graph: start each in its own namespace (``-r __ns:=/arena_0``, its
*world*); every topic above then carries that prefix (``/arena_0/arena/step``,
``/arena_0/ugv_0/obs``, ``/arena_0/clock``), and its robots' agents run in
``/arena_0/<robot>``. One ``central_trainer`` learns from all of them (its ``arenas``).

- ``lockstep`` (training): the step waits for every live robot's action for that (episode, step);
  after ``step_timeout`` s the missing ones get the fallback action (stop), logged and counted.
- ``free`` (deployment): the arena steps at ``control_rate`` Hz with each robot's latest action.

Episode ``e`` is ``env.reset(seed=sim.episode_seed(seed, e))`` (the one scheme of sim.seeding;
a run replays exactly in episode order: docs/interfaces.md). With ``weights_key_file`` its ``/arena/episode`` events and
``/arena/info`` are HMAC-signed: the trainer assembles only episodes the arena started, and
keyed nodes take only signed starts.
"""

from __future__ import annotations

import time

import numpy as np

import sim
from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.arena_graph import ArenaGraph
from ivrl_ros.nodes.arena_viz import ArenaViz
from ivrl_ros.nodes.cli import Param, declare, guarded, key_from, main_for, running
from ivrl_ros.nodes.diagnostics import OK, WARN, Diagnostics
from ivrl_ros.nodes.lockstep import BadAction, LateAction, StepGate

PARAMS = (
    Param("scenario", sim.DEFAULT_SCENARIO, "sim scenario name"),
    Param("seed", 0, "run seed: episode e is reset with sim.episode_seed(seed, e)"),
    Param("mode", "lockstep", "lockstep (training) or free (fixed control rate)", tc.MODES),
    Param("step_timeout", 0.5, "lockstep: seconds to wait for every live robot's action"),
    Param(
        "first_step_timeout", 5.0, "lockstep: timeout of the very first step (agents warming up)"
    ),
    Param(
        "resend_after",
        0.1,
        "lockstep: re-send a step's observation to robots that have not "
        "answered after this many seconds (lost message repair; 0 = never)",
    ),
    Param("control_rate", 10.0, "free: arena steps per second"),
    Param("max_action_age", 2, "free: steps an older action stays usable"),
    Param("episodes", 0, "stop after this many episodes (0 = run until shut down)"),
    Param("wait_for_agents", 30.0, "seconds to wait for every robot's agent before starting"),
    Param(
        "wait_for_trainer",
        False,
        "also wait for central_trainer on /arena/step and /arena/episode before starting",
    ),
    Param(
        "wait_for_recorder",
        False,
        "also wait until ivrl_record reads every team topic "
        "(/recorder/ready) and this arena's topics (team --record)",
    ),
    Param("step_seconds", 0.0, "sim time per env step for /clock and odometry (0: the env's dt)"),
    Param("first_episode", 0, "number of the first episode (a restarted arena continues)"),
    Param("viz_every", 1, "publish odom + markers every N steps (0 = never)"),
    Param(
        "exclusive_action_publisher",
        False,
        "refuse a robot's actions (it gets the fallback) "
        "while more than one node publishes on its "
        "action topic",
    ),
    Param(
        "weights_key_file",
        "",
        "shared key file: sign /arena/episode events and /arena/info with it, so keyed "
        "trainers and agents trust only this arena's episode numbering (empty: "
        "$IVRL_WEIGHTS_KEY_FILE, else unsigned)",
    ),
)


class ArenaNode:
    """Thin ROS wrapper: the env, its publishers, and the step gate. Built lazily by ``main``."""

    def __init__(self, args=None):
        from rclpy.node import Node

        self.node = node = Node("arena")
        self.p = p = declare(node, PARAMS)
        self.log = node.get_logger()
        self.key = key_from(p["weights_key_file"])
        # the node's namespace is its world: '' (one arena) or e.g. /arena_0 (see contract)
        self.world_ns = w = tc.check_world(node.get_namespace())
        self.env = sim.make_env(p["scenario"], seed=int(p["seed"]))
        info = self.env.get_env_info()
        self.info = info
        self.names = list(info["agent_names"])
        self.n, self.n_actions = int(info["n_agents"]), int(info["n_actions"])
        step_qos = qos.step_qos(p["mode"])
        self.free = p["mode"] == "free"
        self.gate = StepGate(
            self.n, self.n_actions, float(p["step_timeout"]), int(p["max_action_age"])
        )

        from std_msgs.msg import Float32MultiArray, Int32MultiArray, String

        at = lambda name: tc.world_topic(w, name)
        self.pub_obs = [
            node.create_publisher(Float32MultiArray, tc.robot_topic(r, tc.OBS, w), step_qos)
            for r in self.names
        ]
        self.pub_util = [
            node.create_publisher(Float32MultiArray, tc.robot_topic(r, tc.UTILITY, w), step_qos)
            for r in self.names
        ]
        self.pub_state = node.create_publisher(Float32MultiArray, at(tc.ARENA_STATE), step_qos)
        self.pub_step = node.create_publisher(Float32MultiArray, at(tc.ARENA_STEP), step_qos)
        self.pub_episode = node.create_publisher(
            String, at(tc.ARENA_EPISODE), qos.EVENTS_HISTORY_QOS
        )
        self.pub_info = node.create_publisher(String, at(tc.ARENA_INFO), qos.LATCHED_QOS)
        self.viz = ArenaViz(node, self.env, w, step_qos, int(p["viz_every"]))
        self.subs = [
            node.create_subscription(
                Int32MultiArray,
                tc.robot_topic(r, tc.ACTION, w),
                guarded(
                    self.log, f"action callback of {r}", lambda msg, i=i: self.on_action(i, msg)
                ),
                step_qos,
            )
            for i, r in enumerate(self.names)
        ]
        self.graph = ArenaGraph(
            node,
            self.names,
            w,
            self.pub_obs,
            self.subs,
            self.pub_step,
            self.pub_episode,
            bool(p["exclusive_action_publisher"]),
            bool(p["wait_for_recorder"]),
        )
        self.graph_timer = node.create_timer(
            1.0, guarded(self.log, "graph check", self.graph.check_publishers)
        )

        self.episode = int(p["first_episode"]) - 1
        if float(p["step_seconds"]) <= 0:
            p["step_seconds"] = float(getattr(self.env, "dt", 0.1))
        self.step = 0
        self.sim_time = 0.0
        self.episodes_done = 0
        self.fallbacks = 0  # total fallback actions applied
        self.fallbacks_episode = 0
        self.bad_actions = 0
        self.resends = 0
        self.obs_msgs: list = []
        self.resend_at = float("inf")
        self.episode_return = 0.0
        self.missing_logged: set[int] = set()
        self.steps_total = 0
        self.pub_info.publish(
            self.signed_json(
                {
                    "scenario": p["scenario"],
                    "seed": int(p["seed"]),
                    "mode": p["mode"],
                    "world": w,
                    "episode_seed_stride": sim.seeding.EPISODE_SEED_STRIDE,
                    "env_info": {
                        k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in info.items()
                    },
                }
            )
        )
        self.diagnostics = Diagnostics(node, w.strip("/") or "arena", self.report)
        self.log.info(
            f"arena{' ' + w if w else ''}: scenario {p['scenario']} ({self.n} robots: "
            f"{', '.join(self.names)}), mode {p['mode']}"
        )

    def report(self):
        """``/diagnostics``: (level, message, values) of this arena."""
        present = int(self.graph.agents_present().sum())
        return (
            OK if present == self.n else WARN,
            f"episode {self.episode} step {self.step}; agents {present}/{self.n}",
            {
                "mode": self.p["mode"],
                "episode": self.episode,
                "step": self.step,
                "episodes_done": self.episodes_done,
                "steps_total": self.steps_total,
                "steps_per_s": self.diagnostics.rate("steps", self.steps_total),
                "agents_present": present,
                "fallbacks": self.fallbacks,
                "bad_actions": self.bad_actions,
                "resends": self.resends,
            },
        )

    # -- input -------------------------------------------------------------------------------
    def on_action(self, i: int, msg) -> None:
        """Robot ``i``'s action: offered to the step gate; anything unusable is logged."""
        try:
            if self.p["exclusive_action_publisher"]:
                n = self.subs[i].get_publisher_count()  # a graph query: no window for a newcomer
                if n > 1:
                    raise BadAction(
                        f"{n} publishers on its action topic (exclusive_action_publisher)"
                    )
            rec = tc.decode_action(msg)
            self.gate.offer(i, rec.episode, rec.step, rec.action)
        except LateAction as e:
            if not self.free:
                self.bad_actions += 1
                self.log.error(f"rejected action from {self.names[i]}: {e}")
        except (tc.ContractError, BadAction) as e:
            self.bad_actions += 1
            self.log.error(f"rejected action from {self.names[i]}: {e}")

    # -- start-up ----------------------------------------------------------------------------
    def wait_ready(self, executor) -> None:
        """Before the first episode: wait (spinning) for every agent, and the trainer if asked."""
        p = self.p
        self.graph.wait_ready(
            executor,
            float(p["wait_for_agents"]),
            bool(p["wait_for_trainer"]),
            bool(p["wait_for_recorder"]),
        )

    def signed_json(self, obj: dict):
        """A control message (episode event, arena info), signed when a key is configured."""
        return tc.encode_json(obj if self.key is None else tc.sign_json(obj, self.key))

    # -- stepping ----------------------------------------------------------------------------
    def begin_episode(self) -> None:
        """Reset the env for the next episode number and publish its first observations."""
        self.episode += 1
        self.step = 0
        self.episode_return = 0.0
        self.fallbacks_episode = 0
        seed = sim.episode_seed(int(self.p["seed"]), self.episode)  # the one scheme (sim.seeding)
        self.env.reset(seed=seed)
        self.viz.reset(self.episode)
        self.pub_episode.publish(
            self.signed_json(
                {"event": "start", "episode": self.episode, "seed": seed, "time": time.time()}
            )
        )
        self.publish_step_inputs(final=False)

    def publish_step_inputs(self, final: bool) -> None:
        """Publish the current observations and state; unless ``final``, open the step gate."""
        env, e, t = self.env, self.episode, self.step
        obs = env.get_obs()
        avail = env.get_avail_actions()
        qos.publish_if_read(self.pub_state, lambda: tc.encode_state(e, t, final, env.get_state()))
        self.obs_msgs = [tc.encode_obs(e, t, final, obs[i], avail[i]) for i in range(self.n)]
        for i in range(self.n):
            self.pub_obs[i].publish(self.obs_msgs[i])
        self.resend_at = time.monotonic() + float(self.p["resend_after"])
        if not final:
            self.gate.open(e, t, np.asarray(env.alive, bool), avail, time.monotonic())
            if not self.free:
                for i in np.flatnonzero(~self.graph.agents_present()):
                    self.gate.excuse(i)  # nobody to wait for: fallback now, reported once
            if self.steps_total == 0:
                self.gate.deadline += max(
                    0.0, float(self.p["first_step_timeout"]) - self.gate.timeout_s
                )

    def resend(self, now: float) -> None:
        """Lockstep repair: re-send this step's observation to live robots yet to answer (a
        reader that matched the arena only just now may miss the first copy). Agents answer a
        repeated observation with the same action."""
        for i in self.gate.missing():
            self.pub_obs[i].publish(self.obs_msgs[i])
        self.resends += len(self.gate.missing())
        self.resend_at = now + float(self.p["resend_after"])

    def advance(self) -> None:
        """Close the step gate, step the env with what it gathered, publish the outcome."""
        res = self.gate.close(free_running=self.free)
        if res.fallback.any():
            self.report_fallbacks(res.fallback)
        self.missing_logged.intersection_update(
            np.flatnonzero(~self.graph.agents_present()).tolist()
        )
        reward, done, info = self.env.step(res.actions)
        self.episode_return += float(reward)
        e, t = self.episode, self.step
        self.step += 1
        self.steps_total += 1
        self.sim_time += float(self.p["step_seconds"])
        if not done:
            # the next observations first: the agents compute while we publish the rest
            self.publish_step_inputs(final=False)
        util = self.env.get_utilities()
        for i in range(self.n):
            qos.publish_if_read(self.pub_util[i], lambda i=i: tc.encode_utility(e, t, util[i]))
        qos.publish_if_read(
            self.pub_step,
            lambda: tc.encode_step(
                tc.StepRecord(
                    e,
                    t,
                    float(reward),
                    bool(done),
                    bool(info.get("battle_won", False)),
                    bool(info.get("episode_limit", False)),
                    int(info.get("enemies_killed", 0)),
                    int(info.get("allies_dead", 0)),
                    res.actions,
                    res.fallback,
                )
            ),
        )
        self.viz.publish(self.sim_time, self.step, self.steps_total, float(self.p["step_seconds"]))
        if done:
            self.end_episode(e, info)

    def report_fallbacks(self, fallback: np.ndarray) -> None:
        """Count the step's fallback actions and say why: absent robots once, timeouts always."""
        k = int(fallback.sum())
        self.fallbacks += k
        self.fallbacks_episode += k
        who = [self.names[i] for i in np.flatnonzero(fallback)]
        absent = ~self.graph.agents_present()
        if self.free:
            self.log.warn(
                f"episode {self.episode} step {self.step}: no recent action from "
                f"{', '.join(who)}; fallback stop ({self.fallbacks} so far)",
                throttle_duration_sec=2.0,
            )
        elif all(absent[i] for i in np.flatnonzero(fallback)):
            new = [i for i in np.flatnonzero(fallback) if i not in self.missing_logged]
            if new:
                self.log.error(
                    f"missing robots {', '.join(self.names[i] for i in new)}: "
                    "no agent subscribed; using the fallback action (stop)"
                )
                self.missing_logged.update(new)
        else:
            self.log.error(
                f"episode {self.episode} step {self.step}: timed out after "
                f"{self.gate.timeout_s:.3f}s waiting for {', '.join(who)}; "
                f"fallback action stop ({self.fallbacks} fallbacks so far)"
            )

    def end_episode(self, e: int, info: dict) -> None:
        """Publish the final observations and the episode's end event; start the next one."""
        self.publish_step_inputs(final=True)
        self.episodes_done += 1
        self.pub_episode.publish(
            self.signed_json(
                {
                    "event": "end",
                    "episode": e,
                    "steps": self.step,
                    "return": self.episode_return,
                    "battle_won": bool(info.get("battle_won", False)),
                    "enemies_killed": int(info.get("enemies_killed", 0)),
                    "n_enemies": int(info.get("n_enemies", 0)),
                    "allies_dead": int(info.get("allies_dead", 0)),
                    "episode_limit": bool(info.get("episode_limit", False)),
                    "fallbacks": self.fallbacks_episode,
                    "fallbacks_total": self.fallbacks,
                    "bad_actions_total": self.bad_actions,
                    "resends_total": self.resends,
                    "time": time.time(),
                }
            )
        )
        if not self.finished:
            self.begin_episode()

    @staticmethod
    def stop_now() -> bool:
        from ivrl_ros.nodes.cli import STOP

        return STOP.is_set()

    @property
    def finished(self) -> bool:
        return self.p["episodes"] > 0 and self.episodes_done >= self.p["episodes"]

    def destroy_node(self) -> None:
        self.env.close()
        self.node.destroy_node()


def spin(arena: ArenaNode, executor) -> None:
    """The arena's loop: step when the gate is ready (lockstep) or on the clock (free)."""
    import rclpy

    arena.wait_ready(executor)
    arena.begin_episode()
    period = 1.0 / float(arena.p["control_rate"]) if arena.free else 0.0
    next_tick = time.monotonic() + period
    while running() and not arena.finished:
        now = time.monotonic()
        if arena.free:
            if now >= next_tick:
                arena.advance()
                # a late tick does not shorten the next period: the agents get a whole period
                # to answer every step (missed ticks are skipped, not caught up back to back)
                next_tick = max(next_tick + period, now + period)
                continue
            executor.spin_once(timeout_sec=min(0.1, next_tick - now))
        else:
            if arena.gate.ready(now):
                arena.advance()
                continue
            if float(arena.p["resend_after"]) > 0:
                if now >= arena.resend_at:
                    arena.resend(now)
                wake = min(arena.gate.deadline, arena.resend_at)
            else:
                wake = arena.gate.deadline
            executor.spin_once(timeout_sec=max(0.0, min(0.1, wake - now)))
    # let the last messages drain before exiting
    end = time.monotonic() + 0.5
    while rclpy.ok() and time.monotonic() < end and not arena.stop_now():
        executor.spin_once(timeout_sec=0.05)


def main(argv=None) -> int:
    """``arena_node`` executable."""
    return main_for("arena_node", __doc__.splitlines()[0], PARAMS, ArenaNode, argv, spin=spin)


if __name__ == "__main__":
    raise SystemExit(main())
