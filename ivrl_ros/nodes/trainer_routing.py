"""central_trainer's per-arena routing: every arena's topics into that arena's assembler.

Each arena (a *world* namespace, '' for the one at the root) numbers its own episodes, so each
gets its own ``EpisodeAssembler``. :class:`ArenaRouter` subscribes to every arena's robots'
``obs`` / ``action`` / ``needs`` / ``utility`` and its ``/arena/state``, ``/arena/step``,
``/arena/episode`` and ``/arena/info``; admits an episode's records once its arena announced its
start (signed, with a key); counts and logs bad input and dropped episodes; and hands the
complete episodes, tagged with their world, to the trainer.
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Callable

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.assembler import Episode, EpisodeAssembler, UnannouncedEpisode
from ivrl_ros.nodes.cli import RejectionLog, guarded

KEY_PARAM = "weights_key_file"


class ArenaRouter:
    """The trainer's inputs from the arenas in ``worlds`` (env ``env_info``, scenario
    ``scenario``). ``clock()`` is the assemblers' time; ``on_mismatch(reason)`` is called when
    an arena's env is not the trainer's."""

    def __init__(
        self,
        node,
        worlds: list[str],
        env_info: dict,
        scenario: str,
        mode: str,
        grace_seconds: float,
        key: bytes | None,
        clock: Callable[[], float],
        on_mismatch: Callable[[str], None],
    ) -> None:
        self.node, self.log = node, node.get_logger()
        self.worlds, self.env_info = worlds, env_info
        self.scenario, self.mode, self.key = scenario, mode, key
        self.clock, self.on_mismatch = clock, on_mismatch
        self.names = list(env_info["agent_names"])
        self.n = int(env_info["n_agents"])
        self.asms = {
            w: EpisodeAssembler(
                self.n,
                int(env_info["obs_shape"]),
                int(env_info["n_actions"]),
                int(env_info["state_shape"]),
                int(env_info["n_needs"]),
                grace_seconds,
                max_steps=int(env_info["episode_limit"]),
            )
            for w in worlds
        }
        # arena episode-end events since the last update (bounded: a flood of forged events, or
        # a trainer that stopped updating, cannot grow it without limit)
        self.recent: deque[dict] = deque(maxlen=4096)
        self.bad_input = 0
        self.rejections = RejectionLog(self.log, node=self.node)
        self.subs: list = []
        for w in worlds:
            self._subscribe_world(w, self.asms[w])

    def set_min_version(self, version: int) -> None:
        """Episodes with actions of older policies are dropped as stale, in every arena."""
        for asm in self.asms.values():
            asm.min_version = version

    @property
    def dropped(self) -> dict[str, int]:
        """Dropped episodes by reason, over every arena."""
        return dict(sum((asm.dropped for asm in self.asms.values()), Counter()))

    @property
    def rejected_unannounced(self) -> int:
        """Records refused because their arena never announced their episode, over every arena."""
        return sum(a.rejected["unannounced"] for a in self.asms.values())

    def poll(self, now: float) -> list[Episode]:
        """The episodes every arena completed by ``now`` (each tagged with its ``world``); the
        episodes dropped meanwhile are logged."""
        out = []
        for w, asm in self.asms.items():
            episodes, drops = asm.poll(now)
            for e, why in drops:
                self.log_drop(e, why, w)
            for ep in episodes:
                ep.world = w
                out.append(ep)
        return out

    def drop_stale(self, ep: Episode, why: str) -> None:
        """Count and log ``ep`` (assembled, not yet used) as dropped stale."""
        self.asms[ep.world].dropped["stale"] += 1
        self.log_drop(ep.episode, why, ep.world)

    def log_drop(self, episode: int, why: str, world: str = "") -> None:
        """Every dropped episode is logged once, with its reason and the counts so far."""
        which = f"{world} episode" if world else "episode"
        self.log.warn(f"dropped {which} {episode} ({why}); dropped so far: {self.dropped}")

    # -- subscriptions ---------------------------------------------------------------------------
    def _subscribe_world(self, w: str, asm: EpisodeAssembler) -> None:
        from std_msgs.msg import Float32MultiArray as F
        from std_msgs.msg import Int32MultiArray as I
        from std_msgs.msg import String

        info, step_qos = self.env_info, qos.step_qos(self.mode)
        d, A, K, S = (
            int(info["obs_shape"]),
            int(info["n_actions"]),
            int(info["n_needs"]),
            int(info["state_shape"]),
        )
        now = self.clock
        at = lambda name: tc.world_topic(w, name)
        # the arena's episode starts first: an episode's records count only once it started
        self._sub(String, at(tc.ARENA_EPISODE), qos.EVENTS_QOS, lambda m: self.on_episode(m, w))
        self._sub(String, at(tc.ARENA_INFO), qos.LATCHED_QOS, lambda m: self.on_info(m, w))
        for i, r in enumerate(self.names):
            self._sub(
                F,
                tc.robot_topic(r, tc.OBS, w),
                step_qos,
                lambda m, i=i: asm.add_obs(i, tc.decode_obs(m, d, A), now()),
            )
            self._sub(
                I,
                tc.robot_topic(r, tc.ACTION, w),
                step_qos,
                lambda m, i=i: asm.add_action(i, tc.decode_action(m), now()),
            )
            self._sub(
                F,
                tc.robot_topic(r, tc.NEEDS, w),
                step_qos,
                lambda m, i=i: asm.add_needs(i, tc.decode_needs(m, K), now()),
            )
            self._sub(
                F,
                tc.robot_topic(r, tc.UTILITY, w),
                step_qos,
                lambda m, i=i: asm.add_utility(i, tc.decode_utility(m, K), now()),
            )
        self._sub(
            F, at(tc.ARENA_STATE), step_qos, lambda m: asm.add_state(tc.decode_state(m, S), now())
        )
        self._sub(
            F, at(tc.ARENA_STEP), step_qos, lambda m: asm.add_step(tc.decode_step(m, self.n), now())
        )

    def _sub(self, msg_type, topic, profile, handler) -> None:
        def cb(msg):
            try:
                handler(msg)
            except UnannouncedEpisode as e:
                if not e.before_start:  # before the first start: joined mid-episode, no attack
                    self.bad_input += 1
                self.rejections.reject(topic, e, warn=e.before_start)
            except tc.ContractError as e:
                self.bad_input += 1
                self.rejections.reject(topic, e)

        self.subs.append(
            self.node.create_subscription(
                msg_type, topic, guarded(self.log, f"callback of {topic}", cb), profile
            )
        )

    # -- the arenas' control messages ------------------------------------------------------------
    def on_info(self, msg, world: str = "") -> None:
        """The arena's env must be the trainer's: a mismatch stops training (``on_mismatch``)."""
        info = tc.decode_json(msg, "arena info")
        if self.key is not None:
            tc.verify_json(info, self.key, f"arena info (give arena_node the same {KEY_PARAM})")
        where = f"arena {world}" if world else "arena"
        arena_env = info.get("env_info", {})
        problems = [
            f"{k}: arena {arena_env.get(k)!r} vs trainer {self.env_info.get(k)!r}"
            for k in ("n_agents", "obs_shape", "state_shape", "n_actions", "n_needs", "agent_names")
            if arena_env.get(k) != self.env_info.get(k)
        ]
        if info.get("scenario") != self.scenario:
            problems.insert(
                0, f"scenario: arena {info.get('scenario')!r} vs trainer {self.scenario!r}"
            )
        if problems:
            self.on_mismatch(f"{where} does not match the trainer's env: " + "; ".join(problems))
            return
        if info.get("mode") != self.mode:
            self.log.warn(f"{where} mode {info.get('mode')!r}, trainer mode {self.mode!r}")

    def on_episode(self, msg, world: str = "") -> None:
        """An arena's episode event: a start admits that episode's records to its assembler
        (with a key, only signed events count); the ends feed the metrics (``recent``)."""
        try:
            ev = tc.decode_episode_event(msg, self.key)
        except tc.ContractError as e:
            if self.key is not None and "unsigned" in str(e):
                raise tc.ContractError(f"{e}; give arena_node the same {KEY_PARAM}") from None
            raise
        if ev["event"] == "start":
            for e, why in self.asms[world].announce(ev["episode"], self.clock()):
                self.log_drop(e, why, world)
        else:
            self.recent.append(ev)
