"""Antenna pointing, ROS-free: command a pan angle and wait until the antenna reports it.

Before the first read at each angle the reader node calls :meth:`PanPointer.command` and
publishes the angle; :meth:`PanPointer.check` then says whether the read may go ahead.
Only a state received after the command counts: a stale report from before it says nothing
about whether the antenna obeyed.
"""

from __future__ import annotations

import enum
import math


class PointStatus(enum.Enum):
    """What the node does with the read it holds."""

    WAIT = 'wait'            # the antenna is on its way
    READY = 'ready'          # the antenna is there: read
    TIMED_OUT = 'timed_out'  # it did not get there in time: fail the rest of the scan


def _positive(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
    return float(value)


def _angle_error(a: float, b: float) -> float:
    return abs(math.remainder(a - b, math.tau))


class PanPointer:
    """Tracks one commanded pan angle and the antenna's reports (rad, s)."""

    def __init__(self, tolerance: float, timeout: float) -> None:
        self.tolerance = _positive(tolerance, 'tolerance')
        self.timeout = _positive(timeout, 'timeout')
        self._target: float | None = None
        self._commanded_at = 0.0
        self._reached = False
        self._fresh: float | None = None
        self.last_state: float | None = None

    @property
    def target(self) -> float | None:
        """The angle last commanded, None before the first command or after a reset."""
        return self._target

    def on_state(self, angle: float) -> bool:
        """Take an antenna report; False (and ignored) when it is not a finite number."""
        if isinstance(angle, bool) or not isinstance(angle, (int, float)) \
                or not math.isfinite(angle):
            return False
        self.last_state = float(angle)
        if self._target is not None:
            self._fresh = float(angle)
        return True

    def command(self, angle: float, now: float) -> None:
        """Point at ``angle`` from time ``now`` (s); the caller publishes the command."""
        if isinstance(angle, bool) or not isinstance(angle, (int, float)) \
                or not math.isfinite(angle):
            raise ValueError(f'angle must be a finite number, got {angle!r}')
        self._target = float(angle)
        self._commanded_at = now
        self._reached = False
        self._fresh = None

    def check(self, now: float) -> PointStatus:
        """Whether the antenna is at the commanded angle at time ``now`` (s).

        Once reached, the angle stays reached until the next command: the reads at one
        angle do not wait again.
        """
        if self._target is None:
            raise RuntimeError('check() before command()')
        if self._reached:
            return PointStatus.READY
        if self._fresh is not None and _angle_error(self._fresh, self._target) <= self.tolerance:
            self._reached = True
            return PointStatus.READY
        if now - self._commanded_at >= self.timeout:
            return PointStatus.TIMED_OUT
        return PointStatus.WAIT

    def reset(self) -> None:
        """Forget the command (a scan ended early); the next read commands again."""
        self._target = None
        self._reached = False
        self._fresh = None
