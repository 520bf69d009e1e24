"""Input counters with throttled log lines, and a /diagnostics publisher."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from rfid_core.names import status_name
from rfid_core.recent_problems import RecentProblems
from rfid_ros import convert

# DiagnosticStatus levels are `byte` fields: rclpy wants them as one-byte bytes objects.
OK: bytes = DiagnosticStatus.OK
WARN: bytes = DiagnosticStatus.WARN
ERROR: bytes = DiagnosticStatus.ERROR
STALE: bytes = DiagnosticStatus.STALE
# Problems within this many seconds (node clock) make the level WARN.
DEFAULT_WINDOW = 10.0


def level_number(level: bytes | int) -> int:
    """A DiagnosticStatus level (one-byte bytes, or an int) as an int."""
    if isinstance(level, (bytes, bytearray)):
        return level[0] if level else 0
    return int(level)


class Health:
    """Counts what a node dropped or survived, logs it throttled, reports it on /diagnostics.

    ``status`` returns the node's own (level, message) at each report; the level reported is
    raised to WARN while a problem was counted within the last ``window`` seconds of the
    node's time (``now``, seconds; the node's clock by default), so a WARN says how the node
    is doing now. Counters (totals since start), the problems in the window (``recent.*``)
    and ``extra`` values become the status's key/values; ``hardware_id`` names the device
    (a serial port and the module's version, the simulated device and its settings).
    """

    def __init__(self, node: Node, name: str, hardware_id: str | Callable[[], str] = '',
                 status: Callable[[], tuple[bytes, str]] | None = None,
                 extra: Callable[[], dict[str, object]] | None = None,
                 period: float = 1.0, throttle: float = 5.0,
                 window: float = DEFAULT_WINDOW,
                 now: Callable[[], float] | None = None) -> None:
        self._node = node
        self._name = name
        self._status = status or (lambda: (OK, 'ok'))
        self._extra = extra or dict
        self._throttle = throttle
        self._now = now or (lambda: convert.clock_seconds(node.get_clock()))
        self._logged: dict[str, float] = {}
        self.counters: Counter[str] = Counter()
        self.recent = RecentProblems(window)
        self.last_problem = ''
        # A callable is asked at each report (a reader that reconnects to another module).
        self._hardware_id = hardware_id
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._timer = node.create_timer(period, self.publish)

    @property
    def hardware_id(self) -> str:
        """The device the status is about, as the next report names it."""
        hw = self._hardware_id
        if not callable(hw):
            return str(hw)
        try:
            return str(hw())
        except Exception as err:  # a device that cannot say: the report still goes out
            return f'unknown ({type(err).__name__}: {err})'

    def set_hardware_id(self, hardware_id: str | Callable[[], str]) -> None:
        """Name the device once the node knows it (e.g. once a lifecycle node configured
        its port, or after a reconnect to another module)."""
        self._hardware_id = hardware_id

    def problem(self, counter: str, message: str) -> None:
        """Count an input that was dropped or a fault that was survived; log it throttled."""
        self.counters[counter] += 1
        self.last_problem = message
        self.recent.note(counter, self._now())
        # One throttle per counter: rclpy's throttle is per call site, so a flood of one kind
        # of problem would silence every other kind.
        now = time.monotonic()
        if now - self._logged.get(counter, -float('inf')) >= self._throttle:
            self._logged[counter] = now
            self._node.get_logger().warn(f'{message} [{counter}: {self.counters[counter]}]')

    def count(self, counter: str, n: int = 1) -> None:
        """Count something normal (reads, scans, commands)."""
        self.counters[counter] += n

    def status(self) -> DiagnosticStatus:
        """The node's status now (what :meth:`publish` sends)."""
        level, message = self._status()
        now = self._now()
        summary = self.recent.summary(now, level_number(level), message)
        values: dict[str, object] = {f'count.{k}': v for k, v in sorted(self.counters.items())}
        values.update({f'recent.{k}': v for k, v in sorted(summary.recent.items())})
        values['window'] = f'{self.recent.window:g}'
        values.update(self._extra())
        if self.last_problem:
            values['last_problem'] = self.last_problem
        # By the node's fully qualified name: two robots' localizers are two statuses.
        name = status_name(self._node.get_fully_qualified_name(), self._name)
        return DiagnosticStatus(level=bytes([summary.level]), name=name,
                                message=summary.message, hardware_id=self.hardware_id,
                                values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])

    def publish(self) -> None:
        """Publish one DiagnosticArray now, stamped with the node's time."""
        msg = DiagnosticArray(status=[self.status()])
        msg.header.stamp = convert.stamp(self._now())
        self._pub.publish(msg)
