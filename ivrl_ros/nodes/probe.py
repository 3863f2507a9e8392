"""An in-process rclpy node for tests, benchmarks and ``team`` to talk to the node processes.

``Probe`` records what arrives on chosen topics (and /rosout), publishes, and waits on
conditions with deadlines while spinning (``wait_for``), never sleeping as synchronisation.
"""
from __future__ import annotations

import time
from collections import defaultdict
from typing import Any, Callable

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile

ROSOUT_ERROR = 40  # rcl_interfaces/msg/Log.ERROR
ROSOUT_WARN = 30


class Probe:
    """Owns an rclpy context + node; ``close()`` shuts both down."""

    def __init__(self, name: str = "probe", args: list[str] | None = None,
                 domain_id: int | None = None):
        self.context = rclpy.Context()
        rclpy.init(args=args, context=self.context, domain_id=domain_id)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list] = defaultdict(list)
        self.stamps: dict[str, list[float]] = defaultdict(list)
        self._pubs: dict[str, Any] = {}
        self._subs: dict[str, Any] = {}
        self.rosout: list = []

    # -- subscriptions -----------------------------------------------------------------------
    def listen(self, topic: str, msg_type, qos: QoSProfile | int = 100,
               callback: Callable | None = None) -> list:
        """Record every message on ``topic`` into ``self.received[topic]`` (returned)."""
        if topic in self._subs:
            return self.received[topic]

        def on_msg(msg, topic=topic):
            self.stamps[topic].append(time.perf_counter())
            self.received[topic].append(msg)
            if callback is not None:
                callback(msg)
        self._subs[topic] = self.node.create_subscription(msg_type, topic, on_msg, qos)
        return self.received[topic]

    def listen_rosout(self) -> list:
        from rcl_interfaces.msg import Log
        from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.rosout = self.listen("/rosout", Log, qos)
        return self.rosout

    def logs(self, node_name: str | None = None, level: int | None = None,
             contains: str | None = None) -> list:
        out = []
        for m in self.rosout:
            if node_name is not None and m.name.split(".")[-1] != node_name \
                    and not m.name.endswith(node_name):
                continue
            if level is not None and m.level < level:
                continue
            if contains is not None and contains not in m.msg:
                continue
            out.append(m)
        return out

    # -- publishing --------------------------------------------------------------------------
    def publisher(self, topic: str, msg_type, qos: QoSProfile | int = 100):
        if topic not in self._pubs:
            self._pubs[topic] = self.node.create_publisher(msg_type, topic, qos)
        return self._pubs[topic]

    def publish(self, topic: str, msg) -> None:
        self._pubs[topic].publish(msg)

    # -- waiting -----------------------------------------------------------------------------
    def spin(self, seconds: float) -> None:
        """Spin for ``seconds`` (to collect what arrives, not to synchronise)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def wait_for(self, predicate: Callable[[], bool], timeout: float, what: str = "") -> bool:
        """Spin until ``predicate()`` holds; raise ``TimeoutError`` after ``timeout`` s."""
        end = time.monotonic() + timeout
        while not predicate():
            left = end - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"timed out after {timeout:.1f}s waiting for {what or predicate}")
            self.executor.spin_once(timeout_sec=min(0.05, left))
        return True

    def wait_subscribed(self, topic: str, n: int = 1, timeout: float = 20.0) -> None:
        """Wait until ``n`` readers matched the publisher on ``topic``."""
        pub = self._pubs[topic]
        self.wait_for(lambda: pub.get_subscription_count() >= n, timeout,
                      f"{n} subscriber(s) on {topic}")

    def wait_publishers(self, topic: str, n: int = 1, timeout: float = 20.0) -> None:
        sub = self._subs[topic]
        self.wait_for(lambda: sub.get_publisher_count() >= n, timeout,
                      f"{n} publisher(s) on {topic}")

    def close(self) -> None:
        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            if self.context.ok():
                rclpy.shutdown(context=self.context)


class ScriptedTeam:
    """Plays every robot from the test node: answers each observation with a random available
    action (and uniform needs weights) tagged ``version``, unless the robot is ``silent``."""

    def __init__(self, probe: Probe, obs_dim: int, n_actions: int, n_needs: int,
                 mode: str = "lockstep", seed: int = 0, needs: bool = True):
        import numpy as np
        from ivrl_ros.nodes import contract as tc
        self.probe, self.tc, self.np = probe, tc, np
        self.d, self.A, self.K = obs_dim, n_actions, n_needs
        self.qos = tc.step_qos(mode)
        self.silent: set[str] = set()
        self.rng = np.random.default_rng(seed)
        self.last_obs: dict = {}
        self.answers: dict = {}
        self.version = 0
        self.needs = needs

    def join(self, robot: str) -> None:
        from std_msgs.msg import Float32MultiArray, Int32MultiArray
        tc, np = self.tc, self.np
        act_topic = tc.robot_topic(robot, tc.ACTION)
        needs_topic = tc.robot_topic(robot, tc.NEEDS)
        self.probe.publisher(act_topic, Int32MultiArray, self.qos)
        self.probe.publisher(needs_topic, Float32MultiArray, self.qos)
        w = np.full(self.K, 1.0 / self.K, np.float32)

        def on_obs(msg, robot=robot):
            rec = tc.decode_obs(msg, self.d, self.A)
            self.last_obs[robot] = rec
            if rec.final or robot in self.silent or not rec.avail[1:].any():
                return
            key = (robot, rec.episode, rec.step)
            if key not in self.answers:  # a re-sent observation gets the same answer
                self.answers = {k: v for k, v in self.answers.items() if k[0] != robot}
                self.answers[key] = int(self.rng.choice(np.flatnonzero(rec.avail)))
            a = self.answers[key]
            self.probe.publish(act_topic, tc.encode_action(rec.episode, rec.step, a, self.version))
            if self.needs:
                self.probe.publish(needs_topic, tc.encode_needs(rec.episode, rec.step,
                                                                self.version, w))
        self.probe.listen(tc.robot_topic(robot, tc.OBS), Float32MultiArray, self.qos, on_obs)
