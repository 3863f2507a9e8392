"""Joins per-robot and arena records from topics into exact multi-agent episodes (no ROS here).

Records arrive on separate topics in any order; each carries (episode, step). An episode is
emitted once every field of every step is present: for t < T each robot's obs, avail, action,
needs weights and utility, the global state and the arena's step result; for t = T (after the
terminal step) the final observations and state. Emitted episodes have exactly the learner's
:class:`~ivrl_ros.learning.episodes.EpisodeArrays` layout (one episode, unpadded), which
``learning.episodes.batch_from_episodes`` pads into the learner's Batch.

Nothing is dropped silently: an episode is rejected, with a reason counted in ``dropped`` and
returned to the caller for logging, when
- ``incomplete``: records are still missing ``grace_s`` seconds after its last record arrived
  (lost messages, or the trainer joined mid-episode), or it never ended and no record of it
  arrived for ``idle_s`` seconds (the arena restarted mid-episode);
- ``overflow``: more than ``max_open`` episodes are open at once (memory bound; sized so that a
  trainer busy with an update for several seconds overflows nothing);
- ``fallback``: the arena applied its fallback action for a robot (not what the policy chose);
- ``mismatch``: a robot's published action differs from what the arena applied;
- ``stale``: an action came from a policy older than ``min_version`` (on-policy learning);
- ``unannounced``: its records were parked (below) and its start never came.
A dead robot (only the no-op available) whose agent message is missing gets the no-op the arena
applied and zero needs weights.

Only episodes the arena announced are assembled (``announced_only``): an episode id enters once
the arena's ``/arena/episode`` start for it arrived (:meth:`EpisodeAssembler.announce`), or as
the episode right after the arena's current one (its first records may overtake the start
event). Records of the ``MAX_AHEAD`` episodes after that are *parked*: kept, but emitted only once
their start arrives, and dropped (``unannounced``) if none arrived within ``idle_s``. DDS orders
nothing across topics and repairs a lost sample of a reliable topic only at the writer's next
heartbeat, so a trainer busy with an update can read several episodes of records before their
starts. A record of any other episode raises :class:`UnannouncedEpisode` (a ContractError the
trainer counts as bad input), so forged episode ids never open, displace or close an episode;
steps beyond ``max_steps`` (the env's episode limit) are refused the same way. A start below the
arena's current episode means the arena restarted its numbering: the episodes still open are
dropped (``incomplete``) and the ids start again. Records of an episode closed recently (late or
repeated) are ignored without a word.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ivrl_ros.nodes import contract as tc

NOOP = 0
MAX_AHEAD = 8  # episodes past the arena's current one + 1 whose records wait for their start


class UnannouncedEpisode(tc.ContractError):
    """A record of an episode the arena did not announce (forged, or, with ``before_start``,
    sent before the first start this assembler saw: it joined mid-episode)."""

    def __init__(self, text: str, before_start: bool = False):
        super().__init__(text)
        self.before_start = before_start


@dataclass
class Episode:
    """One assembled episode, T steps (learner layout, float32 unless noted)."""

    episode: int
    obs: np.ndarray  # [T+1, n, obs_dim]
    state: np.ndarray  # [T+1, S]
    avail: np.ndarray  # [T+1, n, A]
    actions: np.ndarray  # [T, n] int64
    needs_w: np.ndarray  # [T, n, K]
    utilities: np.ndarray  # [T, n, K]
    extrinsic: np.ndarray  # [T]
    terminated: np.ndarray  # [T] 1 = terminal outcome (not a time-limit cut)
    versions: np.ndarray  # [T, n] int64 policy version of each action (-1: substituted no-op)
    battle_won: bool
    enemies_killed: int
    allies_dead: int
    episode_limit: bool
    behaviour_logp: np.ndarray | None = None  # [T, n] log mu(a | o) the robots reported (0: no-op)
    world: str = ""  # the arena's world (namespace, e.g. /arena_0; '' = the one arena)

    @property
    def length(self) -> int:
        return int(self.actions.shape[0])


@dataclass
class _Partial:
    n: int
    obs: dict = field(default_factory=dict)  # (t, i) -> ObsRecord
    state: dict = field(default_factory=dict)  # t -> VectorRecord
    action: dict = field(default_factory=dict)  # (t, i) -> ActionRecord
    needs: dict = field(default_factory=dict)  # (t, i) -> VectorRecord
    utility: dict = field(default_factory=dict)  # (t, i) -> VectorRecord
    step: dict = field(default_factory=dict)  # t -> StepRecord
    length: int | None = None  # T, known from the terminal step result
    ended_at: float | None = None  # time the terminal step result arrived
    last_seen: float = 0.0
    parked_since: float | None = None  # opened before its start arrived (see MAX_AHEAD)


class EpisodeAssembler:
    """Joins one arena's records into episodes (see the module docstring)."""

    def __init__(
        self,
        n_agents: int,
        obs_dim: int,
        n_actions: int,
        state_dim: int,
        n_needs: int,
        grace_s: float = 2.0,
        max_open: int = 64,
        idle_s: float = 30.0,
        max_steps: int | None = None,
        announced_only: bool = True,
    ):
        self.n, self.d, self.A, self.S, self.K = n_agents, obs_dim, n_actions, state_dim, n_needs
        self.grace_s, self.max_open, self.idle_s = grace_s, max_open, idle_s
        self.max_steps, self.announced_only = max_steps, announced_only
        self.open: dict[int, _Partial] = {}
        # started and not yet closed, and recently emitted or dropped: insertion-ordered, each
        # bounded (the oldest entries leave first), so memory stays bounded over a long run
        self.announced: dict[int, None] = {}
        self.closed: dict[int, None] = {}
        self.current: int | None = None  # the arena's latest started episode
        self.dropped: Counter = Counter()
        self.rejected: Counter = Counter()  # records refused: unannounced, before_start
        self.min_version = 0

    def is_closed(self, episode: int) -> bool:
        """Whether ``episode`` was emitted or dropped recently (its records are ignored)."""
        return episode in self.closed

    def _close(self, e: int) -> None:
        self.open.pop(e, None)
        self.announced.pop(e, None)
        self.closed[e] = None
        while len(self.closed) > 4 * self.max_open:
            del self.closed[next(iter(self.closed))]

    def announce(self, episode: int, now: float) -> list[tuple[int, str]]:
        """The arena started ``episode``: its records are accepted from now on. A start below
        the current episode is a restarted arena: the open episodes are dropped (returned as
        ``[(episode, reason text)]``) and the numbering starts again."""
        drops = []
        if self.current is not None and episode < self.current:
            for e in sorted(self.open):
                drops.append(
                    self._drop(
                        e, "incomplete", f"the arena restarted its episode numbering at {episode}"
                    )
                )
            self.announced.clear()
            self.closed.clear()
        self.current = episode
        if episode not in self.closed:
            self.announced[episode] = None
            while len(self.announced) > 4 * self.max_open:
                del self.announced[next(iter(self.announced))]
        return drops

    # -- input -------------------------------------------------------------------------------
    def _get(self, episode: int, step: int, now: float, what: str) -> _Partial | None:
        if self.max_steps is not None and step > self.max_steps:
            raise tc.ContractError(
                f"{what} for episode {episode} step {step}: beyond the episode limit "
                f"{self.max_steps}"
            )
        p = self.open.get(episode)
        if p is None:
            if episode in self.closed:
                return None
            parked = False
            if self.announced_only and not self._admitted(episode):
                if self.current is None or not 0 < episode - self.current - 1 <= MAX_AHEAD:
                    self._refuse(episode, what)
                parked = True
            p = self.open[episode] = _Partial(self.n, parked_since=now if parked else None)
        p.last_seen = now
        return p

    def _admitted(self, episode: int) -> bool:
        """Whether the arena started ``episode`` (or it is the one right after the current)."""
        return episode in self.announced or (
            self.current is not None and episode == self.current + 1
        )

    def _refuse(self, episode: int, what: str) -> None:
        if self.current is None:
            self.rejected["before_start"] += 1
            raise UnannouncedEpisode(
                f"{what} for episode {episode}: no episode start seen yet on /arena/episode "
                "(records are taken from the next episode the arena starts)",
                before_start=True,
            )
        self.rejected["unannounced"] += 1
        raise UnannouncedEpisode(
            f"{what} for episode {episode}, which the arena never started (it is at episode "
            f"{self.current})"
        )

    def _check_step(self, p: _Partial, step: int, final_ok: bool, what: str) -> None:
        if p.length is not None and (step > p.length or (step == p.length and not final_ok)):
            raise tc.ContractError(
                f"{what} for step {step} after the episode ended at step {p.length}"
            )

    def add_obs(self, i: int, rec: tc.ObsRecord, now: float) -> None:
        p = self._get(rec.episode, rec.step, now, "observation")
        if p is not None:
            self._check_step(p, rec.step, True, "observation")
            p.obs[(rec.step, i)] = rec

    def add_state(self, rec: tc.VectorRecord, now: float) -> None:
        p = self._get(rec.episode, rec.step, now, "state")
        if p is not None:
            self._check_step(p, rec.step, True, "state")
            p.state[rec.step] = rec

    def add_action(self, i: int, rec: tc.ActionRecord, now: float) -> None:
        p = self._get(rec.episode, rec.step, now, "action")
        if p is not None:
            self._check_step(p, rec.step, False, "action")
            if not 0 <= rec.action < self.A:
                raise tc.ContractError(f"unknown action id {rec.action} (valid 0..{self.A - 1})")
            p.action[(rec.step, i)] = rec

    def add_needs(self, i: int, rec: tc.VectorRecord, now: float) -> None:
        p = self._get(rec.episode, rec.step, now, "needs weights")
        if p is not None:
            self._check_step(p, rec.step, False, "needs weights")
            p.needs[(rec.step, i)] = rec

    def add_utility(self, i: int, rec: tc.VectorRecord, now: float) -> None:
        p = self._get(rec.episode, rec.step, now, "utility")
        if p is not None:
            self._check_step(p, rec.step, False, "utility")
            p.utility[(rec.step, i)] = rec

    def add_step(self, rec: tc.StepRecord, now: float) -> None:
        p = self._get(rec.episode, rec.step, now, "step result")
        if p is None:
            return
        self._check_step(p, rec.step, False, "step result")
        p.step[rec.step] = rec
        if rec.done:
            p.length = rec.step + 1
            p.ended_at = now

    # -- output ------------------------------------------------------------------------------
    def missing(self, p: _Partial) -> list[str]:
        """Human-readable list of missing records (first few) of an ended episode."""
        T, n, out = p.length, self.n, []
        for t in range(T + 1):
            if t not in p.state:
                out.append(f"state[{t}]")
            for i in range(n):
                if (t, i) not in p.obs:
                    out.append(f"obs[{t},{i}]")
            if t == T:
                break
            if t not in p.step:
                out.append(f"step[{t}]")
            for i in range(n):
                dead = (t, i) in p.obs and not p.obs[(t, i)].avail[1:].any()
                # a fallback needs no agent record: _build rejects the episode as 'fallback'
                exempt = dead or (t in p.step and bool(p.step[t].fallback[i]))
                if (t, i) not in p.action and not exempt:
                    out.append(f"action[{t},{i}]")
                if (t, i) not in p.needs and not exempt:
                    out.append(f"needs[{t},{i}]")
                if (t, i) not in p.utility:
                    out.append(f"utility[{t},{i}]")
            if len(out) > 12:
                break
        return out

    def poll(self, now: float) -> tuple[list[Episode], list[tuple[int, str]]]:
        """Emit complete episodes; drop hopeless ones. -> (episodes, [(episode, reason text)])."""
        done, drops = [], []
        while len(self.open) > self.max_open:  # the memory bound: oldest first, with a reason
            e = min(self.open)
            drops.append(self._drop(e, "overflow", f"more than {self.max_open} episodes open"))
        for e in sorted(self.open):
            p = self.open[e]
            if p.parked_since is not None and not self._admitted(e):
                if now - p.parked_since > self.idle_s:  # still no start: give it up
                    drops.append(
                        self._drop(
                            e,
                            "unannounced",
                            f"records for {self.idle_s:g}s but no start on /arena/episode "
                            f"(the arena is at episode {self.current})",
                        )
                    )
                continue
            p.parked_since = None  # started (or never parked)
            if p.length is None:
                # never ended: given up only once nothing of it arrived for idle_s
                if now - p.last_seen > self.idle_s:
                    drops.append(
                        self._drop(
                            e,
                            "incomplete",
                            f"no terminal step result; no record for {self.idle_s:g}s",
                        )
                    )
                continue
            miss = self.missing(p)
            if miss:
                # grace counts from its last record: an episode still being filled is kept
                if now - max(p.ended_at, p.last_seen) > self.grace_s:
                    drops.append(self._drop(e, "incomplete", "missing " + ", ".join(miss[:12])))
                continue
            ep, why = self._build(e, p)
            if ep is None:
                drops.append(self._drop(e, why[0], why[1]))
            else:
                self._close(e)
                done.append(ep)
        return done, drops

    def _drop(self, e: int, reason: str, text: str) -> tuple[int, str]:
        self._close(e)
        self.dropped[reason] += 1
        return e, f"{reason}: {text}"

    def _build(self, e: int, p: _Partial):
        T, n = p.length, self.n
        obs = np.zeros((T + 1, n, self.d), np.float32)
        avail = np.zeros((T + 1, n, self.A), np.float32)
        state = np.zeros((T + 1, self.S), np.float32)
        actions = np.zeros((T, n), np.int64)
        versions = np.full((T, n), -1, np.int64)
        needs = np.zeros((T, n, self.K), np.float32)
        logp = np.zeros((T, n), np.float32)
        util = np.zeros((T, n, self.K), np.float32)
        ext = np.zeros(T, np.float32)
        term = np.zeros(T, np.float32)
        for t in range(T + 1):
            state[t] = p.state[t].values
            for i in range(n):
                o = p.obs[(t, i)]
                obs[t, i], avail[t, i] = o.obs, o.avail
        for t in range(T):
            if p.step[t].fallback.any():
                i = int(np.flatnonzero(p.step[t].fallback)[0])
                return None, ("fallback", f"step {t}: robot {i} got the arena's fallback action")
        for t in range(T):
            s = p.step[t]
            ext[t] = s.reward
            for i in range(n):
                util[t, i] = p.utility[(t, i)].values
                a = p.action.get((t, i))
                if a is None:  # dead robot without a message: the arena applied the no-op
                    actions[t, i] = int(s.actions[i])
                    continue
                if a.action != int(s.actions[i]):
                    return None, (
                        "mismatch",
                        f"step {t}: robot {i} sent action {a.action}, the "
                        f"arena applied {int(s.actions[i])}",
                    )
                if a.policy_version < self.min_version:
                    return None, (
                        "stale",
                        f"step {t}: robot {i} acted with policy version "
                        f"{a.policy_version} < {self.min_version}",
                    )
                actions[t, i], versions[t, i] = a.action, a.policy_version
                nw = p.needs.get((t, i))
                if nw is not None:
                    needs[t, i], logp[t, i] = nw.values, nw.behaviour_logp
        last = p.step[T - 1]
        term[T - 1] = 0.0 if last.episode_limit else 1.0
        return Episode(
            e,
            obs,
            state,
            avail,
            actions,
            needs,
            util,
            ext,
            term,
            versions,
            last.battle_won,
            last.enemies_killed,
            last.allies_dead,
            last.episode_limit,
            logp,
        ), None
