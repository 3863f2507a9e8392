"""A test helper: the test node plays every robot instead of agent_node processes.

``ScriptedTeam`` answers each robot's observation with a random available action (and uniform
needs weights), so arena_node and central_trainer can be tested without agents. Imported by the
ROS tests as ``from scripted_team import ScriptedTeam`` (pytest puts ``test/`` on the path).
"""

from __future__ import annotations

import numpy as np
from std_msgs.msg import Float32MultiArray, Int32MultiArray, String

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.probe import Probe


class ScriptedTeam:
    """Plays every robot from the test node: answers each observation with a random available
    action (and uniform needs weights) tagged ``version``, unless the robot is ``silent``."""

    def __init__(
        self,
        probe: Probe,
        obs_dim: int,
        n_actions: int,
        n_needs: int,
        mode: str = "lockstep",
        seed: int = 0,
        needs: bool = True,
        world: str = "",
    ):
        self.probe = probe
        self.world = world
        # like agent_node, ignore observations more than one episode ahead of the arena's
        # latest start (a forged far-future observation would otherwise end the answers)
        self.events = probe.listen(tc.world_topic(world, tc.ARENA_EPISODE), String, qos.EVENTS_QOS)
        self.seen_events = 0
        self.arena_episode: int | None = None
        self.d, self.A, self.K = obs_dim, n_actions, n_needs
        self.qos = qos.step_qos(mode)
        self.silent: set[str] = set()
        self.answering: set[str] = set()
        self.reading: set[str] = set()
        self.rng = np.random.default_rng(seed)
        self.last_obs: dict = {}
        self.alive: dict[tuple[str, int, int], bool] = {}  # (robot, episode, step): could act
        self.answers: dict = {}
        self.version = 0
        self.needs = needs
        self.weights: dict[str, np.ndarray] = {}  # a robot's needs weights (default uniform)

    def join(self, robot: str, answer: bool = True) -> None:
        """Answer ``robot``'s observations from now on. ``answer=False``: only read them for
        now (no action publisher, so the arena counts the robot absent); a later ``join``
        answers. Reading early puts the robot's reader before those a test makes afterwards,
        and an executor serves ready readers in the order they were made."""
        obs_topic = tc.robot_topic(robot, tc.OBS, self.world)
        act_topic = tc.robot_topic(robot, tc.ACTION, self.world)
        needs_topic = tc.robot_topic(robot, tc.NEEDS, self.world)
        if answer:
            self.probe.publisher(act_topic, Int32MultiArray, self.qos)
            self.probe.publisher(needs_topic, Float32MultiArray, self.qos)
            self.answering.add(robot)
        if robot in self.reading:
            return
        self.reading.add(robot)
        w = np.full(self.K, 1.0 / self.K, np.float32)

        def on_obs(msg, robot=robot):
            rec = tc.decode_obs(msg, self.d, self.A)
            if len(self.alive) > 100_000:
                self.alive.clear()
            self.alive[(robot, rec.episode, rec.step)] = bool(rec.avail[1:].any()) and not rec.final
            if self.ahead(rec.episode):
                return
            prev = self.last_obs.get(robot)
            if prev is not None and (rec.episode, rec.step) < (prev.episode, prev.step):
                return  # a backlog under load: the arena has moved on, an answer would be rejected
            self.last_obs[robot] = rec
            if robot not in self.answering or robot in self.silent:
                return
            if rec.final or not rec.avail[1:].any():
                return
            key = (robot, rec.episode, rec.step)
            if key not in self.answers:  # a re-sent observation gets the same answer
                self.answers = {k: v for k, v in self.answers.items() if k[0] != robot}
                self.answers[key] = int(self.rng.choice(np.flatnonzero(rec.avail)))
            a = self.answers[key]
            self.probe.publish(act_topic, tc.encode_action(rec.episode, rec.step, a, self.version))
            if self.needs:
                self.probe.publish(
                    needs_topic,
                    tc.encode_needs(
                        rec.episode, rec.step, self.version, self.weights.get(robot, w)
                    ),
                )

        self.probe.listen(obs_topic, Float32MultiArray, self.qos, on_obs)

    def ahead(self, episode: int) -> bool:
        """Whether ``episode`` is more than one ahead of the arena's latest started episode."""
        for msg in self.events[self.seen_events :]:
            try:
                ev = tc.decode_episode_event(msg)
            except tc.ContractError:
                continue
            if ev["event"] == "start":
                self.arena_episode = ev["episode"]
        self.seen_events = len(self.events)
        return self.arena_episode is not None and episode > self.arena_episode + 1
