"""Node health on ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``, the standard topic).

Every node makes one :class:`Diagnostics` with a ``report`` callable returning ``(level,
message, values)``; about once a second (``period``) it publishes one ``DiagnosticStatus``
named after the node's fully qualified name (``/ugv_0/agent``, ``/arena``,
``/central_trainer``), ``hardware_id`` the robot or the node's role, and ``values`` as
``KeyValue`` strings (booleans ``true`` / ``false``, floats with 6 significant digits). Nothing
is built while nobody reads the topic. The keys of each node are listed in docs/topics.md.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from ivrl_ros.nodes import qos
from ivrl_ros.nodes.cli import guarded

#: the standard topic every diagnostic aggregator and rqt_robot_monitor read (absolute name)
DIAGNOSTICS = "/diagnostics"
#: diagnostic_msgs/DiagnosticStatus levels
OK, WARN, ERROR, STALE = 0, 1, 2, 3

Report = Callable[[], tuple[int, str, Mapping[str, Any]]]


def text(value: Any) -> str:
    """A diagnostic value as the string a ``KeyValue`` carries."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


class Diagnostics:
    """Publishes ``report()`` of ``node`` on ``/diagnostics`` every ``period`` seconds."""

    def __init__(self, node, hardware_id: str, report: Report, period: float = 1.0) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        self.node, self.hardware_id, self.report = node, hardware_id, report
        self.name = node.get_fully_qualified_name()
        self.msgs = (DiagnosticArray, DiagnosticStatus, KeyValue)
        self.pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, qos.VIZ_QOS)
        self.last: dict[str, tuple[float, float]] = {}  # rate(): name -> (time, count)
        self.timer = node.create_timer(
            period, guarded(node.get_logger(), f"{self.name}: diagnostics", self.publish)
        )

    def rate(self, name: str, count: float) -> float | str:
        """Per-second rate of the counter ``name`` since the previous call ("n/a" at first)."""
        import time

        now = time.monotonic()
        last = self.last.get(name)
        self.last[name] = (now, count)
        if last is None or now <= last[0]:
            return "n/a"
        return (count - last[1]) / (now - last[0])

    def rejections(self, count: int) -> tuple[float | str, bool]:
        """(``rejected_per_s``, whether input was rejected since the previous report) of the
        node's rejection counter ``count``: the deployment nodes WARN while it moves."""
        rate = self.rate("rejected", count)
        return rate, isinstance(rate, float) and rate > 0

    def build(self):
        """The ``DiagnosticArray`` of the current report (one status)."""
        array_t, status_t, kv_t = self.msgs
        level, message, values = self.report()
        status = status_t(
            level=bytes([level]),
            name=self.name,
            message=message,
            hardware_id=self.hardware_id,
            values=[kv_t(key=k, value=text(v)) for k, v in values.items()],
        )
        msg = array_t(status=[status])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        return msg

    def publish(self) -> None:
        """Publish the current report if anyone reads ``/diagnostics``."""
        qos.publish_if_read(self.pub, self.build)


def values_of(msg, name: str) -> dict[str, str] | None:
    """The ``KeyValue`` pairs of the status called ``name`` in a ``DiagnosticArray`` (None if
    it has none): for tests and scripts that watch ``/diagnostics``."""
    for s in msg.status:
        if s.name == name:
            return {kv.key: kv.value for kv in s.values}
    return None
