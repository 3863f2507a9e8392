"""Action gathering for one arena step, without ROS (the arena node feeds it from topics).

:class:`StepGate` is opened with the step's (episode, step), live robots and available actions.
It accepts one valid action per live robot and rejects anything else with a specific
:class:`BadAction` reason. In lockstep mode the step is ready when every live robot answered or
the timeout passed; in free-running mode the arena steps on its own clock and takes the latest
valid action of each robot (answers to older observations within ``max_age`` steps count, if the
action is still available). Missing answers get the fallback action (stop), and are counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

NOOP, STOP = 0, 1  # sim action ids (docs/interfaces.md)


class BadAction(ValueError):
    """An action message that cannot be used for the open step."""


class LateAction(BadAction):
    """An answer to an earlier step (within ``max_age``): kept as the robot's latest action for
    free-running mode; an error in lockstep mode, where the step already fell back."""


@dataclass
class GateResult:
    """What the arena applies for the step, and which robots got the fallback action."""

    actions: np.ndarray  # int64 (n,) what the arena applies
    fallback: np.ndarray  # bool (n,) robots that got the fallback action


@dataclass
class StepGate:
    """Gathers one valid action per live robot for the open (episode, step)."""

    n_agents: int
    n_actions: int
    timeout_s: float = 0.5
    max_age: int = 2
    episode: int = -1
    step: int = -1
    live: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    avail: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int8))
    deadline: float = 0.0
    actions: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    answered: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    # latest valid action per robot for free-running mode: (episode, step, action)
    latest: list = field(default_factory=list)
    excused: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    # (episode, step) -> (applied actions, fallback) of the last steps, to recognise repeats
    history: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.latest = [None] * self.n_agents

    def open(
        self, episode: int, step: int, live: np.ndarray, avail: np.ndarray, now: float
    ) -> None:
        """Start gathering for (episode, step); the lockstep deadline is ``now + timeout_s``."""
        self.episode, self.step = int(episode), int(step)
        self.live = np.asarray(live, bool).copy()
        self.avail = np.asarray(avail, np.int8).copy()
        self.deadline = now + self.timeout_s
        self.actions = np.where(self.live, STOP, NOOP).astype(np.int64)
        self.answered = ~self.live  # dead robots need no answer
        self.excused = np.zeros(self.n_agents, bool)

    def offer(self, agent: int, episode: int, step: int, action: int) -> None:
        """Take robot ``agent``'s action for (episode, step) or raise :class:`BadAction`."""
        if not 0 <= agent < self.n_agents:
            raise BadAction(f"unknown robot index {agent}")
        if not 0 <= action < self.n_actions:
            raise BadAction(f"unknown action id {action} (valid 0..{self.n_actions - 1})")
        if action == NOOP and (episode, step) < (self.episode, self.step):
            return  # a dead robot's late no-op: nothing waits for it
        if episode != self.episode or step > self.step:
            raise BadAction(
                f"action for episode {episode} step {step}, but the arena is at "
                f"episode {self.episode} step {self.step}"
            )
        if step < self.step:
            past = self.history.get((episode, step))
            if past is not None and not past[1][agent] and past[0][agent] == action:
                return  # a repeated answer (to a re-sent observation) of a step already taken
            if step < self.step - self.max_age:
                raise BadAction(
                    f"stale action for episode {episode} step {step} (arena at step {self.step})"
                )
            if self.avail[agent, action]:
                self.latest[agent] = (episode, step, action)
            raise LateAction(
                f"late action for episode {episode} step {step} (arena at step {self.step})"
            )
        if not self.live[agent]:
            if action == NOOP:
                return  # the dead robot's only action: expected, nothing to wait for
            raise BadAction(f"action {action} for dead robot {agent} (only no-op {NOOP} allowed)")
        if not self.avail[agent, action]:
            raise BadAction(f"action {action} is not available to robot {agent} at step {step}")
        if self.excused[agent]:  # it was thought absent, but it answered in time: take it
            self.excused[agent] = self.answered[agent] = False
        if self.answered[agent]:
            if self.actions[agent] == action:
                return  # a repeated answer (to a re-sent observation): idempotent
            raise BadAction(
                f"conflicting duplicate action {action} for episode {episode} step "
                f"{step} (already got {int(self.actions[agent])})"
            )
        self.actions[agent] = action
        self.answered[agent] = True
        self.latest[agent] = (episode, step, action)

    def excuse(self, agent: int) -> None:
        """Do not wait for ``agent`` (no agent present): it gets the fallback action."""
        if self.live[agent] and not self.answered[agent]:
            self.answered[agent] = self.excused[agent] = True

    def ready(self, now: float) -> bool:
        """Lockstep: every live robot answered, or the timeout passed."""
        return bool(self.answered.all()) or now >= self.deadline

    def missing(self) -> np.ndarray:
        """Indices of the robots still to answer."""
        return np.flatnonzero(~self.answered)

    def close(self, free_running: bool = False) -> GateResult:
        """The actions to apply: answers, else (free-running) a recent answer, else stop."""
        actions = self.actions.copy()
        fallback = ~self.answered | self.excused
        if free_running:
            for i in np.flatnonzero(fallback):
                last = self.latest[i]
                if last is None:
                    continue
                ep, st, a = last
                if ep == self.episode and self.step - st <= self.max_age and self.avail[i, a]:
                    actions[i], fallback[i] = a, False
        for i in np.flatnonzero(fallback):
            actions[i] = STOP if self.avail[i, STOP] else int(np.flatnonzero(self.avail[i])[0])
        self.history[(self.episode, self.step)] = (actions, fallback)
        for key in [k for k in self.history if k < (self.episode, self.step - self.max_age)]:
            del self.history[key]
        return GateResult(actions, fallback)
