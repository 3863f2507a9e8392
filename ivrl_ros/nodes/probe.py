"""An in-process rclpy node for tests, benchmarks and ``team`` to talk to the node processes.

A public tool: ``team`` listens through it, ``bench/ros_latency.py`` measures with it, and
scripts may use it to watch or drive a running team.

``Probe`` records what arrives on chosen topics (and /rosout), publishes, and waits on
conditions with deadlines while spinning (``wait_for``), never sleeping as synchronisation.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile

from ivrl_ros.nodes.dds_profile import use_project_profile

ROSOUT_ERROR = 40  # rcl_interfaces/msg/Log.ERROR
ROSOUT_WARN = 30


class Probe:
    """Owns an rclpy context + node; ``close()`` shuts both down."""

    def __init__(
        self, name: str = "probe", args: list[str] | None = None, domain_id: int | None = None
    ):
        self.context = rclpy.Context()
        use_project_profile()  # the same DDS profile as the nodes it talks to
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
    def listen(
        self, topic: str, msg_type, qos: QoSProfile | int = 100, callback: Callable | None = None
    ) -> list:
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
        """Record every log line of every node (``/rosout``, latched back to start-up)."""
        from rcl_interfaces.msg import Log
        from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

        qos = QoSProfile(
            depth=1000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.rosout = self.listen("/rosout", Log, qos)
        return self.rosout

    def logs(
        self, node_name: str | None = None, level: int | None = None, contains: str | None = None
    ) -> list:
        """Recorded ``/rosout`` lines, filtered by node name, minimum level and substring."""
        out = []
        for m in self.rosout:
            if (
                node_name is not None
                and m.name.split(".")[-1] != node_name
                and not m.name.endswith(node_name)
            ):
                continue
            if level is not None and m.level < level:
                continue
            if contains is not None and contains not in m.msg:
                continue
            out.append(m)
        return out

    # -- publishing --------------------------------------------------------------------------
    def publisher(self, topic: str, msg_type, qos: QoSProfile | int = 100):
        """The probe's publisher on ``topic`` (created on first use)."""
        if topic not in self._pubs:
            self._pubs[topic] = self.node.create_publisher(msg_type, topic, qos)
        return self._pubs[topic]

    def publish(self, topic: str, msg) -> None:
        """Publish ``msg`` on ``topic`` (its publisher made by :meth:`publisher`)."""
        self._pubs[topic].publish(msg)

    # -- waiting -----------------------------------------------------------------------------
    def spin(self, seconds: float) -> None:
        """Spin for ``seconds`` (to collect what arrives, not to synchronise)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def wait_for(
        self, predicate: Callable[[], bool], timeout: float, what: str = "", poll: float = 0.05
    ) -> bool:
        """Spin until ``predicate()`` holds; raise ``TimeoutError`` after ``timeout`` s.

        The predicate is evaluated at most once per ``poll`` seconds, and in between every
        callback that comes due is served. Evaluated after each single callback, an expensive
        predicate (loading a checkpoint, scanning the recorded log) starved the callbacks it
        waited on: under load a test's scripted team fell 20 s behind the arena it answered."""
        end = time.monotonic() + timeout
        while not predicate():
            now = time.monotonic()
            if now >= end:
                raise TimeoutError(
                    f"timed out after {timeout:.1f}s waiting for {what or predicate}"
                )
            slice_end = min(now + poll, end)
            while (left := slice_end - time.monotonic()) > 0:
                self.executor.spin_once(timeout_sec=left)  # serves one callback, or times out
        return True

    def wait_subscribed(self, topic: str, n: int = 1, timeout: float = 20.0) -> None:
        """Wait until ``n`` readers matched the publisher on ``topic``."""
        pub = self._pubs[topic]
        self.wait_for(
            lambda: pub.get_subscription_count() >= n, timeout, f"{n} subscriber(s) on {topic}"
        )

    def wait_publishers(self, topic: str, n: int = 1, timeout: float = 20.0) -> None:
        """Wait until ``n`` writers matched the subscription on ``topic``."""
        sub = self._subs[topic]
        self.wait_for(
            lambda: sub.get_publisher_count() >= n, timeout, f"{n} publisher(s) on {topic}"
        )

    def close(self) -> None:
        """Shut down the executor, node and context."""
        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            if self.context.ok():
                rclpy.shutdown(context=self.context)
