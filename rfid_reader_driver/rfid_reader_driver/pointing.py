"""Antenna pointing, ROS-free: aim the antenna at each scan angle and say when it is there.

:class:`PanPointer` (``pointing: pan``): before the first read at each angle the reader node
calls :meth:`PanPointer.command` and publishes the angle; :meth:`PanPointer.check` then says
whether the read may go ahead. Only a state received after the command counts: a stale report
from before it says nothing about whether the antenna obeyed.

:class:`BasePointer` (``pointing: base``): the antenna is fixed on the robot, so the robot
itself turns in place to each scan angle (heading-only MOVE commands) and turns back to the
heading it had when the scan began. Odometry confirms every turn. The reads keep the angle of
the *original* base frame, so a scan pointed this way means what a pan scan means.

:class:`ScanRate` counts completed scans over the last minute of a clock.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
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


class _Aim:
    """The state machine both pointers share: one wanted angle at a time (rad, s).

    After :meth:`_aim` the angle is not reached until :meth:`_confirmed` (a sample received
    after the command puts the antenna there); once reached it stays reached until the next
    command, so the reads at one angle do not wait again; without confirmation the angle
    times out ``timeout`` after the command.
    """

    def __init__(self, tolerance: float, timeout: float) -> None:
        self.tolerance = _positive(tolerance, 'tolerance')
        self.timeout = _positive(timeout, 'timeout')
        self._wanted: float | None = None
        self._commanded_at = 0.0
        self._reached = False

    def _aim(self, wanted: float, now: float) -> None:
        self._wanted = wanted
        self._commanded_at = now
        self._reached = False

    def _confirmed(self, now: float) -> bool:
        raise NotImplementedError

    def _on_reached(self) -> None:
        """The angle has just been confirmed."""

    def check(self, now: float) -> PointStatus:
        """READY, WAIT or TIMED_OUT for the wanted angle at time ``now`` (s)."""
        if self._wanted is None:
            raise RuntimeError('check() before command()')
        if self._reached:
            return PointStatus.READY
        if self._confirmed(now):
            self._reached = True
            self._on_reached()
            return PointStatus.READY
        if now - self._commanded_at >= self.timeout:
            return PointStatus.TIMED_OUT
        return PointStatus.WAIT

    def _forget(self) -> None:
        self._wanted = None
        self._reached = False


class PanPointer(_Aim):
    """Tracks one commanded pan angle and the antenna's reports (rad, s)."""

    def __init__(self, tolerance: float, timeout: float) -> None:
        super().__init__(tolerance, timeout)
        self._fresh: float | None = None
        self.last_state: float | None = None

    @property
    def target(self) -> float | None:
        """The angle last commanded, None before the first command or after a reset."""
        return self._wanted

    def on_state(self, angle: float) -> bool:
        """Take an antenna report; False (and ignored) when it is not a finite number."""
        if isinstance(angle, bool) or not isinstance(angle, (int, float)) \
                or not math.isfinite(angle):
            return False
        self.last_state = float(angle)
        if self._wanted is not None:
            self._fresh = float(angle)
        return True

    def command(self, angle: float, now: float) -> None:
        """Point at ``angle`` from time ``now`` (s); the caller publishes the command."""
        self._aim(_finite_angle(angle, 'angle'), now)
        self._fresh = None

    def _confirmed(self, now: float) -> bool:
        return self._fresh is not None \
            and _angle_error(self._fresh, self._wanted) <= self.tolerance

    def reset(self) -> None:
        """Forget the command (a scan ended early); the next read commands again."""
        self._forget()
        self._fresh = None


def _finite_angle(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise ValueError(f'{name} must be a finite number, got {value!r}')
    return float(value)


# What the motion executor says a window came to (MotionResult.status), as the node names them.
TURN_DONE = 'done'
TURN_ABORTED = 'aborted'
TURN_REFUSED = 'refused'
TURN_STATUSES = (TURN_DONE, TURN_ABORTED, TURN_REFUSED)
# Turns commanded again for one angle when the executor ended the turn off the angle.
MAX_RETRIES = 2
# Two stamps closer than this (s) are one: a stamp goes through the messages as integer ns.
_STAMP_MATCH = 1e-6


@dataclass(frozen=True)
class TurnReport:
    """The executor's report of one window (a ``motion_result``), as it came (untrusted):
    its status (one of :data:`TURN_STATUSES`, or the raw value) and the command it is of."""

    status: str | int
    command_stamp: float
    scan_id: int
    heading: float
    distance: float
    duration: float


class BasePointer(_Aim):
    """Turns the robot to each scan angle and back, confirmed by odometry (rad, s).

    The node feeds every odometry sample to :meth:`on_odom`. At the start of a scan
    :meth:`begin` takes the current heading as the scan's origin; :meth:`command` gives the
    in-place turn (relative, within [-pi, pi]) that brings the robot to ``origin + angle``,
    or None when it is already there; :meth:`finish` gives the turn back to the origin; the
    caller says what it published with :meth:`sent`. :meth:`check` says READY once the turn
    is over and odometry received after that puts the yaw within ``tolerance`` of the wanted
    one with the robot still, TIMED_OUT ``timeout`` after the command.

    When the turn is over: with :attr:`expect_reports` (an executor publishes its results)
    once the executor has reported the turn's window (done, aborted or refused) or the
    window has ended, since until then the executor may still be correcting the heading on
    its own, tighter, tolerance, so a robot within ``tolerance`` but not finished is not at
    its angle yet. Without reports (a base that executes the commands itself) at once. A
    turn the executor ended off the angle (a window too short, a command refused) is
    commanded again (:meth:`retry`, at most :data:`MAX_RETRIES` times) within the timeout.

    Once an angle is reached, :meth:`disturbed` tells whether the robot has since moved:
    nothing commands it then, so any motion beyond ``tolerance`` of where it stood, or not
    standing still, is a disturbance.
    """

    def __init__(self, tolerance: float, timeout: float) -> None:
        super().__init__(tolerance, timeout)
        self.yaw: float | None = None
        self.still = False
        self.expect_reports = False
        self._origin: float | None = None
        self._fresh = False
        self._sent: tuple[float, int, float, float] | None = None  # stamp, scan, heading, s
        self._reported = False
        self._retries = 0
        self._reached_yaw: float | None = None
        self.returning = False

    @property
    def origin(self) -> float | None:
        """The heading the scan began at (odometry yaw), None outside a scan."""
        return self._origin

    @property
    def target(self) -> float | None:
        """The yaw wanted now (odometry frame), None when no turn is pending."""
        return self._wanted

    def on_odom(self, yaw: float, still: bool) -> bool:
        """Take an odometry sample; False (and ignored) when the yaw is not finite."""
        if isinstance(yaw, bool) or not isinstance(yaw, (int, float)) or not math.isfinite(yaw):
            return False
        self.yaw = float(yaw)
        self.still = bool(still)
        if self._wanted is not None:
            self._fresh = True
        return True

    def begin(self) -> bool:
        """Start a scan at the current heading; False while no odometry has been seen."""
        if self.yaw is None:
            return False
        self._origin = self.yaw
        self._forget()
        self._sent = None
        self.returning = False
        return True

    def _turn_to(self, wanted: float, now: float) -> float | None:
        self._aim(wanted, now)
        self._sent = None
        self._retries = 0
        turn = math.remainder(wanted - self.yaw, math.tau)
        # Already there: the odometry at hand confirms it, no motion is needed.
        self._fresh = abs(turn) <= self.tolerance
        return None if self._fresh else turn

    def command(self, angle: float, now: float) -> float | None:
        """The turn that points the antenna at ``angle`` of the scan's origin frame."""
        angle = _finite_angle(angle, 'angle')
        if self._origin is None or self.yaw is None:
            raise RuntimeError('command() before begin()')
        self.returning = False
        return self._turn_to(math.remainder(self._origin + angle, math.tau), now)

    def finish(self, now: float) -> float | None:
        """The turn back to the scan's origin heading (the end of the scan)."""
        if self._origin is None or self.yaw is None:
            raise RuntimeError('finish() before begin()')
        self.returning = True
        return self._turn_to(self._origin, now)

    def sent(self, stamp: float, scan_id: int, heading: float, duration: float) -> None:
        """The turn just given was published as this command (its stamp on the clock of
        ``now``): its report, or the end of its window, ends it."""
        self._sent = (float(stamp), int(scan_id), float(heading), float(duration))
        self._reported = False
        self._fresh = False

    def on_report(self, report: TurnReport) -> bool:
        """Take the executor's report of a window; True when it is of the turn in flight
        (which is then over: only odometry received after it confirms the angle)."""
        sent = self._sent
        if sent is None or self._reported or report.status not in TURN_STATUSES:
            return False
        stamp, scan_id, heading, duration = sent
        values = (report.command_stamp, report.heading, report.distance, report.duration)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            return False
        if (report.scan_id != scan_id or report.distance != 0.0 or report.heading != heading
                or report.duration != duration
                or abs(report.command_stamp - stamp) > _STAMP_MATCH):
            return False
        self._reported = True
        self._fresh = False
        return True

    def _turning(self, now: float) -> bool:
        """True while the executor may still be executing the turn in flight."""
        if self._sent is None or not self.expect_reports or self._reported:
            return False
        stamp, _, _, duration = self._sent
        return now < stamp + duration

    def _on_target(self) -> bool:
        return self.yaw is not None and _angle_error(self.yaw, self._wanted) <= self.tolerance

    def _confirmed(self, now: float) -> bool:
        return not self._turning(now) and self._fresh and self.still and self._on_target()

    def _on_reached(self) -> None:
        self._reached_yaw = self.yaw

    def settled_off(self, now: float) -> bool:
        """True when the executor has ended the turn (reported, or its window is over) and
        the robot stands still off the wanted angle: a turn again may bring it there."""
        return (self.expect_reports and self._sent is not None and not self._reached
                and self._wanted is not None and not self._turning(now) and self._fresh
                and self.still and not self._on_target() and self._retries < MAX_RETRIES)

    def retry(self) -> float:
        """The turn that brings the robot from where it stands to the wanted angle (the
        timeout still runs from the first command of this angle)."""
        if self._wanted is None or self.yaw is None:
            raise RuntimeError('retry() before command()')
        self._retries += 1
        self._sent = None
        self._fresh = False
        return math.remainder(self._wanted - self.yaw, math.tau)

    def disturbed(self) -> bool:
        """True when the robot moved or drifted off a reached angle (reads would be wrong)."""
        if not self._reached or self._reached_yaw is None or self.yaw is None:
            return False
        return not self.still or _angle_error(self.yaw, self._reached_yaw) > self.tolerance

    def turned_away(self) -> bool:
        """True when the robot is (or may be) off the scan's origin heading."""
        if self._origin is None:
            return False
        return self.yaw is None or _angle_error(self.yaw, self._origin) > self.tolerance

    def _forget(self) -> None:
        super()._forget()
        self._reached_yaw = None

    def reset(self) -> None:
        """Forget the scan (it ended or broke); the next scan begins afresh."""
        self._origin = None
        self._forget()
        self._fresh = False
        self._sent = None
        self.returning = False


class ScanRate:
    """Completed scans within the last ``window`` seconds of a clock, per minute."""

    def __init__(self, window: float = 60.0) -> None:
        self.window = _positive(window, 'window')
        self._times: deque[float] = deque()

    def add(self, now: float) -> None:
        """A scan completed at ``now`` (s)."""
        if self._times and now < self._times[-1]:
            self._times.clear()  # the clock went back (a simulation restarted)
        self._times.append(now)

    def per_minute(self, now: float) -> float:
        """Scans per minute over the window ending at ``now``."""
        if self._times and now < self._times[-1]:
            self._times.clear()
        while self._times and self._times[0] <= now - self.window:
            self._times.popleft()
        return len(self._times) * 60.0 / self.window
