"""What the arena node sees of the ROS graph: whose agents are present, whether the trainer and
the recorder listen, and who else publishes on a robot's action topic.

Graph queries only (matched readers and writers, node names); the arena's stepping never waits on
them except before its first episode (:meth:`ArenaGraph.wait_ready`).
"""

from __future__ import annotations

import time

import numpy as np

from ivrl_ros.nodes import contract as tc
from ivrl_ros.nodes import qos
from ivrl_ros.nodes.cli import guarded, running


class ArenaGraph:
    """The arena's view of its peers, over its own publishers ``pub_obs`` (per robot),
    ``pub_step`` and ``pub_episode`` and its per-robot action subscriptions ``action_subs``."""

    def __init__(
        self,
        node,
        names: list[str],
        world_ns: str,
        pub_obs: list,
        action_subs: list,
        pub_step,
        pub_episode,
        exclusive_actions: bool,
        wait_for_recorder: bool,
    ) -> None:
        from std_msgs.msg import String

        self.node, self.log = node, node.get_logger()
        self.names, self.world_ns, self.n = names, world_ns, len(names)
        self.pub_obs, self.action_subs = pub_obs, action_subs
        self.pub_step, self.pub_episode = pub_step, pub_episode
        self.exclusive_actions = exclusive_actions
        self.action_publishers = [1] * self.n  # publishers seen on each robot's action topic
        self.recorder_ready: tuple[str, list[str]] | None = None  # (node, topics), once latched
        if wait_for_recorder:
            node.create_subscription(
                String,
                tc.RECORDER_READY,
                guarded(self.log, "recorder ready", self.on_recorder_ready),
                qos.LATCHED_QOS,
            )

    def check_publishers(self) -> None:
        """Log (once per change) a robot action topic with more than one publisher: anyone on
        the domain can answer for a robot, and the arena cannot tell whose message it got."""
        for i, r in enumerate(self.names):
            n = self.action_subs[i].get_publisher_count()
            if n > 1 and n != self.action_publishers[i]:
                topic = tc.robot_topic(r, tc.ACTION, self.world_ns)
                who = [
                    f"{x.node_namespace.rstrip('/')}/{x.node_name}"
                    for x in self.node.get_publishers_info_by_topic(topic)
                ]
                self.log.error(
                    f"{n} publishers on {topic} ({', '.join(who)}): another node "
                    f"answers for {r}"
                    + (
                        "; its actions are refused until one is left"
                        if self.exclusive_actions
                        else ""
                    )
                )
            self.action_publishers[i] = n

    def on_recorder_ready(self, msg) -> None:
        """ivrl_record's latched ``/recorder/ready``: its node name and the topics it reads."""
        try:
            self.recorder_ready = tc.decode_recorder_ready(msg)
        except tc.ContractError as e:
            self.log.error(f"rejected {tc.RECORDER_READY}: {e}")

    def recorder_reads_arena_topics(self) -> bool:
        """ivrl_record has said it is ready, and this arena's own publishers know its readers
        (the writer's side of the match, which decides what a volatile reader gets)."""
        if self.recorder_ready is None:
            return False
        recorder, topics = self.recorder_ready
        mine = {pub.topic_name for pub in self.node.publishers}
        for topic in set(topics) & mine:
            readers = self.node.get_subscriptions_info_by_topic(topic)
            if not any(
                f"{r.node_namespace.rstrip('/')}/{r.node_name}" == recorder for r in readers
            ):
                return False
        return True

    def agents_present(self) -> np.ndarray:
        """Robots whose agent is subscribed to its observations and publishes actions."""
        return np.array(
            [
                self.pub_obs[i].get_subscription_count() > 0
                and self.action_subs[i].get_publisher_count() > 0
                for i in range(self.n)
            ]
        )

    def trainer_listening(self) -> bool:
        """A trainer reads /arena/step, and every reader of /arena/episode in the graph (the
        trainer's among them) is matched: it trusts an episode only after seeing its start."""
        readers = self.node.get_subscriptions_info_by_topic(self.pub_episode.topic_name)
        return (
            self.pub_step.get_subscription_count() > 0
            and any(r.node_name == "central_trainer" for r in readers)
            and self.pub_episode.get_subscription_count() >= len(readers)
        )

    def wait_ready(
        self, executor, limit: float, wait_for_trainer: bool, wait_for_recorder: bool
    ) -> None:
        """Before the first episode: wait (spinning) up to ``limit`` s for every agent, and the
        trainer and the recorder if asked; then log who is still missing."""
        end = time.monotonic() + limit
        while limit > 0 and time.monotonic() < end and running():
            trainer_ok = not wait_for_trainer or self.trainer_listening()
            recorder_ok = not wait_for_recorder or self.recorder_reads_arena_topics()
            if self.agents_present().all() and trainer_ok and recorder_ok:
                break
            executor.spin_once(timeout_sec=0.05)
        missing = [self.names[i] for i in np.flatnonzero(~self.agents_present())]
        if limit > 0 and missing:
            self.log.error(
                f"missing robots after {limit:.0f}s: {', '.join(missing)} "
                "(no agent on their obs/action topics); they get the fallback action"
            )
        if wait_for_trainer and self.pub_step.get_subscription_count() == 0:
            self.log.error("no trainer subscribed to /arena/step; starting anyway")
        if wait_for_recorder and not self.recorder_reads_arena_topics():
            self.log.error(
                f"ivrl_record not ready after {limit:.0f}s (no {tc.RECORDER_READY}, "
                "or it reads none of this arena's topics yet); starting anyway: the "
                "bag misses the start"
            )
        elif wait_for_recorder:
            self.log.info("ivrl_record reads every team topic; starting")
