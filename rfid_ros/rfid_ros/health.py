"""Input counters with throttled log lines, and a /diagnostics publisher."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from rfid_core.names import status_name

# DiagnosticStatus levels are `byte` fields: rclpy wants them as one-byte bytes objects.
OK: bytes = DiagnosticStatus.OK
WARN: bytes = DiagnosticStatus.WARN
ERROR: bytes = DiagnosticStatus.ERROR
STALE: bytes = DiagnosticStatus.STALE


class Health:
    """Counts what a node dropped or survived, logs it throttled, reports it on /diagnostics.

    ``status`` returns the node's (level, message) at each report; counters and ``extra``
    values become the status's key/values.
    """

    def __init__(self, node: Node, name: str, hardware_id: str = '',
                 status: Callable[[], tuple[bytes, str]] | None = None,
                 extra: Callable[[], dict[str, object]] | None = None,
                 period: float = 1.0, throttle: float = 5.0) -> None:
        self._node = node
        self._name = name
        self._status = status or (lambda: (OK, 'ok'))
        self._extra = extra or dict
        self._throttle = throttle
        self._logged: dict[str, float] = {}
        self.counters: Counter[str] = Counter()
        self.last_problem = ''
        # The device the status is about (a serial port and the module's version); a node may
        # set it once it knows more, e.g. after a reconnect.
        self.hardware_id = hardware_id
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._timer = node.create_timer(period, self.publish)

    def problem(self, counter: str, message: str) -> None:
        """Count an input that was dropped or a fault that was survived; log it throttled."""
        self.counters[counter] += 1
        self.last_problem = message
        # One throttle per counter: rclpy's throttle is per call site, so a flood of one kind
        # of problem would silence every other kind.
        now = time.monotonic()
        if now - self._logged.get(counter, -float('inf')) >= self._throttle:
            self._logged[counter] = now
            self._node.get_logger().warn(f'{message} [{counter}: {self.counters[counter]}]')

    def count(self, counter: str, n: int = 1) -> None:
        """Count something normal (reads, scans, commands)."""
        self.counters[counter] += n

    def publish(self) -> None:
        """Publish one DiagnosticArray now."""
        level, message = self._status()
        values = {f'count.{k}': v for k, v in sorted(self.counters.items())}
        values.update(self._extra())
        if self.last_problem:
            values['last_problem'] = self.last_problem
        # By the node's fully qualified name: two robots' localizers are two statuses.
        name = status_name(self._node.get_fully_qualified_name(), self._name)
        status = DiagnosticStatus(level=level, name=name, message=message,
                                  hardware_id=self.hardware_id,
                                  values=[KeyValue(key=k, value=str(v))
                                          for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(msg)
