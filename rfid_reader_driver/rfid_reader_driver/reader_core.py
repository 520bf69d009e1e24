"""The reader's decisions, ROS-free: scan sequencing, antenna pointing, sharing the base,
reconnecting a lost reader and the health the reader reports.

:class:`ReaderCore` takes events (a clock tick, odometry, the antenna's state, the robot's
true pose, a command seen on ``cmd_motion``, a new target tag, the node stopping) and
returns actions for the node to carry out
(:class:`PublishRead`, :class:`PointAntenna`, :class:`TurnBase`, :class:`Problem`,
:class:`Count`, :class:`Alarm`). It makes the reads itself through the
:class:`~rfid_reader_driver.backend.ReaderBackend` it is given (backends are ROS-free).

How the antenna is pointed is one :class:`Pointing` object per kind: :class:`FixedPointing`
(``none``: the angles only label the reads; ``ports``: an antenna per angle, on its own
reader port), :class:`PanPointing` (a pan unit confirms each angle)
and :class:`BasePointing` (the robot turns in place, confirmed by odometry, and turns back
before the scan's last read is published; it shares the base with the planner through a
:class:`~rfid_reader_driver.arbitration.CommandArbiter`). The node's docstring says how.

Health: ERROR while the reader is not connected, or once every read the backend made (and
every angle the antenna had to reach) has failed for ``failure_window`` seconds, so that a
planner, which holds on ERROR, holds; WARN while a problem was counted within the last
``failure_window`` seconds; OK otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
import threading
from typing import Any

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import ScanPlan
from rfid_core.settings import setting, validate
from rfid_reader_driver.arbitration import Command, CommandArbiter, MOVE, STOP
from rfid_reader_driver.backend import ReaderBackend, ReadResult, ReadStatus
from rfid_reader_driver.pointing import (
    BasePointer,
    PanPointer,
    PointStatus,
    ScanRate,
    TURN_STATUSES,
    TurnReport,
)
from rfid_reader_driver.scanner import ReadSlot, Scanner
from rfid_reader_driver.serial_backend import normalise_epc

POINTINGS = ('none', 'pan', 'base', 'ports')
# Levels of :meth:`ReaderCore.status`; the node maps them to DiagnosticStatus levels.
OK, WARN, ERROR = 'ok', 'warn', 'error'
# Backend reads that must have failed in a row (over failure_window) before ERROR.
MIN_FAILED_READS = 3


# --- actions ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class PublishRead:
    """Publish this read on ``rfid/reads``."""

    slot: ReadSlot
    result: ReadResult


@dataclass(frozen=True)
class PointAntenna:
    """Publish this angle (rad) on ``rfid/antenna/command``."""

    angle: float


@dataclass(frozen=True)
class TurnBase:
    """Publish a heading-only MOVE on ``cmd_motion`` (distance 0), stamped ``stamp`` (s of
    the core's clock: the executor's report of it names that stamp)."""

    heading: float
    duration: float
    scan_id: int
    reason: str
    stamp: float


@dataclass(frozen=True)
class Problem:
    """Count an input dropped or a fault survived, and log it throttled."""

    counter: str
    message: str


@dataclass(frozen=True)
class Count:
    """Count something normal."""

    counter: str
    n: int = 1


@dataclass(frozen=True)
class Alarm:
    """Say this on the console as an error, throttled (the reader cannot work as it is)."""

    message: str


Action = PublishRead | PointAntenna | TurnBase | Problem | Count | Alarm


@dataclass(frozen=True)
class Settings:
    """What the core reads from the node's parameters (s, rad, m/s): the reader node's
    parameters of these names are these fields (``rfid_ros.settings_params``)."""

    scan_when_still: bool = setting(
        True, 'Start scans only while odometry says the robot stands still; abort on motion.')
    still_speed: float = setting(
        0.005, 'Below this speed (m/s and rad/s) the robot stands still.', 0.0, 1.0)
    pan_tolerance: float = setting(
        0.02, 'pan/base: antenna state (pan) or odometry yaw (base) within this of the wanted '
        'angle counts as there (rad); base: at an angle the robot must then stay within '
        'this of where it stood.', 1e-4, math.pi)
    pan_timeout: float = setting(
        5.0, 'pan/base: time to reach an angle before the rest of the scan fails (s).',
        0.01, 600.0)
    base_turn_duration: float = setting(
        5.0, 'base: duration of the heading-only MOVE commands that turn the robot (s).',
        0.01, 600.0)
    base_scan_pause: float = setting(
        2.0, 'base: after a scan, time the planner has to command the base before the next '
        'scan turns the robot (s).', 0.0, 600.0)
    failure_window: float = setting(
        5.0, 'Health: WARN while a problem was counted within this long (s); ERROR once every '
        'read the reader made has failed for this long.', 0.1, 3600.0)

    def __post_init__(self) -> None:
        validate(self)


def finite_number(value: object) -> float | None:
    """``value`` as a float if it is a finite real number (not a bool), else None."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        return None
    return float(value)


# --- pointing strategies ---------------------------------------------------------------------

class Pointing:
    """How the antenna gets to each scan angle; this base class is a fixed antenna."""

    kind = 'none'
    waiting = 'waiting for the antenna'
    timeout_counter = 'pan_timeouts'
    what = 'antenna'
    holds_last_read = False

    def configure(self, settings: Settings) -> None:
        """Take new settings (a runtime parameter change)."""

    def on_odom(self, yaw: float | None, still: bool) -> bool:
        """Take an odometry sample; False when this strategy cannot use it."""
        return True

    def on_antenna(self, angle: object) -> bool:
        """Take an antenna state report; False when it is unusable."""
        return True

    def on_command(self, cmd: Command, now: float, in_scan: bool) -> list[Action]:
        """A command seen on ``cmd_motion``; only base pointing listens."""
        return []

    def on_report(self, report: TurnReport, now: float) -> list[Action]:
        """The motion executor's report of a window; only base pointing listens."""
        return []

    def reports_expected(self, present: bool) -> None:
        """Whether an executor that reports its windows is there (base pointing waits for
        the report of each turn then)."""

    def step(self, now: float, scan_id: int) -> list[Action]:
        """While a read waits for the antenna: what to command again, if anything."""
        return []

    def may_start(self, now: float) -> bool:
        """Whether a scan may start now (the robot may scan: checked by the core)."""
        return True

    def broken(self, may_scan: bool) -> str:
        """Why the scan in progress must end now, or ''."""
        return '' if may_scan else 'robot moved during the scan'

    def aim(self, angle: float, now: float, scan_id: int) -> list[Action]:
        """Start pointing at ``angle`` (the first read at a new angle)."""
        return []

    def check(self, now: float) -> PointStatus:
        """Whether the read at hand may be made."""
        return PointStatus.READY

    def finish(self, now: float, scan_id: int) -> list[Action]:
        """The scan's reads are made (only when :attr:`holds_last_read`)."""
        return []

    def aborted(self, now: float, scan_id: int) -> list[Action]:
        """The scan broke off: what to do about the pointing."""
        return []

    def scan_started(self) -> None:
        """A scan starts."""

    def scan_done(self, now: float) -> None:
        """A scan completed (or its last read is out)."""

    def reset(self) -> None:
        """Forget the scan's pointing."""

    def home(self) -> list[Action]:
        """Bring the antenna to its rest position (scanning stops)."""
        return []

    def antenna_pose(self, pose: Pose2D | None) -> Pose2D | None:
        """The true pose the antenna reads from, given the robot's."""
        return pose

    def extra(self) -> dict[str, object]:
        """Values for /diagnostics."""
        return {}


class FixedPointing(Pointing):
    """``pointing: none``: a fixed antenna; the angles only label the reads. Also
    ``pointing: ports``: one fixed antenna per scan angle, each on its own reader port; the
    backend reads each angle on the port mounted there, so nothing moves and no read waits."""


class PanPointing(Pointing):
    """``pointing: pan``: command the pan unit, wait for its state to report the angle."""

    kind = 'pan'

    def __init__(self, settings: Settings) -> None:
        self.pointer = PanPointer(settings.pan_tolerance, settings.pan_timeout)

    def configure(self, settings: Settings) -> None:
        self.pointer.tolerance, self.pointer.timeout = settings.pan_tolerance, settings.pan_timeout

    def on_antenna(self, angle: object) -> bool:
        return self.pointer.on_state(angle)

    def aim(self, angle: float, now: float, scan_id: int) -> list[Action]:
        self.pointer.command(angle, now)
        return [PointAntenna(float(angle))]

    def check(self, now: float) -> PointStatus:
        return self.pointer.check(now)

    def reset(self) -> None:
        self.pointer.reset()

    def home(self) -> list[Action]:
        # The pan unit faces ahead (angle 0) while the reader does not scan.
        self.pointer.reset()
        return [PointAntenna(0.0)]

    def extra(self) -> dict[str, object]:
        return {'antenna.target': self.pointer.target, 'antenna.state': self.pointer.last_state}


class BasePointing(Pointing):
    """``pointing: base``: turn the robot in place to each angle and back, only while no other
    node's MOVE window runs; another node's command aborts the scan. A turn is over once the
    executor reports it (when one reports: :meth:`reports_expected`) or its window ends, and
    odometry after that confirms the angle (see
    :class:`~rfid_reader_driver.pointing.BasePointer`)."""

    kind = 'base'
    waiting = 'turning the robot'
    timeout_counter = 'base_timeouts'
    what = 'robot'
    holds_last_read = True

    def __init__(self, settings: Settings, arbiter: CommandArbiter | None = None) -> None:
        self.pointer = BasePointer(settings.pan_tolerance, settings.pan_timeout)
        self.arbiter = arbiter or CommandArbiter()
        self.settings = settings
        self.foreign_in_scan = ''

    def configure(self, settings: Settings) -> None:
        self.settings = settings
        self.pointer.tolerance, self.pointer.timeout = settings.pan_tolerance, settings.pan_timeout

    def on_odom(self, yaw: float | None, still: bool) -> bool:
        return yaw is not None and self.pointer.on_odom(yaw, still)

    def on_command(self, cmd: Command, now: float, in_scan: bool) -> list[Action]:
        verdict = self.arbiter.judge(cmd, now)
        if verdict.own:
            return []
        if verdict.counter:
            return [Problem(verdict.counter, verdict.problem)]
        if in_scan:
            self.foreign_in_scan = verdict.kind.upper()
        return [Count('foreign_commands')]

    def on_report(self, report: TurnReport, now: float) -> list[Action]:
        if report.status not in TURN_STATUSES:
            return [Problem('bad_motion_results',
                            f'motion result with an unknown status {report.status!r} ignored')]
        if self.pointer.on_report(report):
            return [Count('turn_reports')]
        # Another node's window reported over: the next scan may start (its motion is done).
        if self.arbiter.window_over(report.command_stamp, report.scan_id, report.heading,
                                    report.distance, report.duration, now):
            return [Count('window_reports')]
        return []

    def reports_expected(self, present: bool) -> None:
        self.pointer.expect_reports = bool(present)

    def step(self, now: float, scan_id: int) -> list[Action]:
        if not self.pointer.settled_off(now):
            return []
        return self._turn(self.pointer.retry(), scan_id, now) + [Count('base_turn_retries')]

    def may_start(self, now: float) -> bool:
        # Only while the planner waits for a scan: its last window is over.
        self.arbiter.clock_reset(now)
        if now < self.arbiter.foreign_until:
            return False
        return self.pointer.begin()

    def broken(self, may_scan: bool) -> str:
        # Standing still is not asked of a scan that turns the robot: see disturbed().
        if self.foreign_in_scan:
            return f'another node commanded the base ({self.foreign_in_scan})'
        # While turning, motion is expected; once at an angle, the robot must stay there.
        return 'robot moved during the scan' if self.pointer.disturbed() else ''

    def _turn(self, turn: float | None, scan_id: int, now: float) -> list[Action]:
        if turn is None:
            return []
        heading = float(max(-math.pi, min(math.pi, turn)))
        duration = float(self.settings.base_turn_duration)
        reason = self.arbiter.mark(heading, duration, scan_id)
        self.pointer.sent(now, scan_id, heading, duration)
        return [TurnBase(heading, duration, scan_id, reason, now), Count('base_turns')]

    def aim(self, angle: float, now: float, scan_id: int) -> list[Action]:
        return self._turn(self.pointer.command(angle, now), scan_id, now)

    def check(self, now: float) -> PointStatus:
        return self.pointer.check(now)

    def finish(self, now: float, scan_id: int) -> list[Action]:
        return self._turn(self.pointer.finish(now), scan_id, now)

    def aborted(self, now: float, scan_id: int) -> list[Action]:
        out: list[Action] = []
        if not self.foreign_in_scan and self.pointer.turned_away():
            # Best effort: leave the robot facing the way it did, as the planner expects,
            # and start no scan before that turn is over.
            out = self._turn(self.pointer.finish(now), scan_id, now)
            self.arbiter.hold(now + self.settings.base_turn_duration)
        self.foreign_in_scan = ''
        return out

    def scan_started(self) -> None:
        self.foreign_in_scan = ''

    def scan_done(self, now: float) -> None:
        self.arbiter.hold(now + self.settings.base_scan_pause)

    def reset(self) -> None:
        self.pointer.reset()

    def antenna_pose(self, pose: Pose2D | None) -> Pose2D | None:
        """The robot's position with the heading the scan began at (the reads' angles are in
        that frame)."""
        base = self.pointer
        if pose is None or base.origin is None or base.yaw is None:
            return pose
        turned = math.remainder(base.yaw - base.origin, math.tau)
        return Pose2D(pose.x, pose.y, math.remainder(pose.yaw - turned, math.tau))

    def extra(self) -> dict[str, object]:
        return {'base.origin': self.pointer.origin, 'base.target': self.pointer.target,
                'base.yaw': self.pointer.yaw}


def make_pointing(kind: str, settings: Settings) -> Pointing:
    """The strategy of ``pointing: kind``."""
    if kind in ('none', 'ports'):
        return FixedPointing()
    if kind == 'pan':
        return PanPointing(settings)
    if kind == 'base':
        return BasePointing(settings)
    raise ValueError(f'pointing must be one of {", ".join(POINTINGS)}, got {kind!r}')


# --- the core --------------------------------------------------------------------------------

class _FailureWatch:
    """Backend reads in a row that failed, and when the run began (for ERROR)."""

    def __init__(self) -> None:
        self.count = 0
        self.since = math.inf
        self.last = -math.inf
        self.error = ''

    def add(self, ok: bool, now: float, error: str) -> None:
        if ok:
            self.count, self.since, self.last, self.error = 0, math.inf, -math.inf, ''
            return
        if self.count == 0 or now < self.since:
            self.since = now  # a new run (or the clock went back: start it again)
        self.count += 1
        self.last, self.error = now, error

    def failing_for(self, now: float, window: float) -> float | None:
        """How long every read has failed, when that is at least ``window`` and recent."""
        if self.count < MIN_FAILED_READS or not 0.0 <= now - self.last <= window:
            return None
        span = now - self.since
        return span if span >= window else None


class ReaderCore:
    """Sequences scans over ``plan``, points the antenna, reads through ``backend``."""

    def __init__(self, plan: ScanPlan, backend: ReaderBackend, pointing: str | Pointing = 'none',
                 settings: Settings | None = None, target_epc: str = '') -> None:
        self.settings = settings or Settings()
        self._check(self.settings)
        self.scanner = Scanner(plan)
        self.backend = backend
        self.pointing = pointing if isinstance(pointing, Pointing) \
            else make_pointing(pointing, self.settings)
        self.target = normalise_epc(target_epc)
        self.rate = ScanRate()
        self.true_pose: Pose2D | None = None
        self._odom_seen = False
        self._still = False
        # Why the scan in progress must end, latched when an event says so: a robot that
        # moved and stopped again between two ticks (odometry queued behind a read) still
        # moved during the scan.
        self._broken = ''
        # Odometry samples that said the base moved, counted as the node receives them
        # (heard_odom, from any thread). A worker (CoreWorker) hands on_odom the samples that
        # arrive during a blocking read only after the read, by when the scan's last read
        # would have completed its scan: the count says at once that the base moved.
        self._moves_heard = 0
        self._moves_lock = threading.Lock()
        self._pending: ReadSlot | None = None
        self._held: tuple[ReadSlot, ReadResult] | None = None
        self._last_angle: float | None = None
        self._waiting = False
        self._failures = _FailureWatch()
        self._problem_at = -math.inf
        self._problem = ''
        self._now = 0.0

    @staticmethod
    def _check(s: Settings) -> None:
        # A Settings checks its values when made: only its type is left to check.
        if not isinstance(s, Settings):
            raise ValueError(f'settings must be a Settings, got {type(s).__name__}')

    def configure(self, settings: Settings) -> None:
        """New settings (an accepted runtime parameter change)."""
        self._check(settings)
        self.settings = settings
        self.pointing.configure(settings)

    def set_target(self, epc: str, now: float) -> list[Action]:
        """Look for tag ``epc`` from now on ('' = any tag); ValueError if it is not hex.

        The backend is told when it filters by tag itself (``set_target``). A scan in
        progress ends at once (its remaining reads are published as failed): one scan, one
        tag, so the localizer never fuses reads of two tags.
        """
        target = normalise_epc(epc)
        if target == self.target:
            return []
        setter = getattr(self.backend, 'set_target', None)
        if setter is not None:
            setter(target)
        self.target = target
        self._now = now
        out: list[Action] = [Count('target_changes')]
        if self.in_scan:
            self._abort('the target tag changed', 'target_aborts', now, out, expected=True)
        return out

    def stop(self, now: float) -> list[Action]:
        """Scanning stops (the node is deactivated): the scan in progress ends (its remaining
        reads are published as failed) and the antenna goes home: a pan unit to angle 0, a
        base-pointed robot back to the heading its scan began at."""
        self._now = now
        out: list[Action] = []
        if self.in_scan:
            self._abort('the reader stopped scanning', 'stopped_scans', now, out,
                        expected=True)
        out += self.pointing.home()
        return out

    # --- state ---

    @property
    def in_scan(self) -> bool:
        """True from a scan's first read to its last one published."""
        return self._pending is not None or self.scanner.in_scan or self._held is not None

    def antenna_pose(self) -> Pose2D | None:
        """The true pose the simulated antenna reads from."""
        return self.pointing.antenna_pose(self.true_pose)

    def _connected(self) -> bool:
        try:
            return bool(self.backend.health().connected)
        except Exception:
            return False

    # --- events ---

    def on_truth(self, pose: Pose2D | None) -> list[Action]:
        """The robot's true pose (simulation); None for one that could not be converted."""
        if pose is None or not all(finite_number(v) is not None
                                   for v in (pose.x, pose.y, pose.yaw)):
            return self._problems(Problem('bad_truth', 'non-finite ground-truth pose ignored'))
        self.true_pose = pose
        return []

    def on_odom(self, yaw: float | None, speeds: Sequence[float]) -> list[Action]:
        """An odometry sample: its yaw (None when unusable) and its speeds (m/s, rad/s)."""
        still = self._standing(speeds)
        if still is None:
            return self._problems(Problem('bad_odom', 'non-finite odometry twist ignored'))
        yaw = finite_number(yaw)
        if not self.pointing.on_odom(yaw, still):
            return self._problems(Problem('bad_odom', 'non-finite odometry pose ignored'))
        self._odom_seen = True
        self._still = still
        if self.in_scan and not self._broken:
            self._broken = self.pointing.broken(self._motion_allows_scans())
        return []

    def heard_odom(self, speeds: Sequence[float]) -> None:
        """An odometry sample as the node receives it, before :meth:`on_odom` takes it in
        order: thread-safe, decides nothing. A sample that says the base moves makes the read
        in progress (if any) one made while the base moved."""
        if self._standing(speeds) is False:
            with self._moves_lock:
                self._moves_heard += 1

    def _standing(self, speeds: Sequence[float]) -> bool | None:
        """Whether the speeds say the base stands still (every one within still_speed);
        None when they are no speeds (empty, or one not a finite number)."""
        values = [finite_number(v) for v in speeds]
        if not values or any(v is None for v in values):
            return None
        return all(abs(v) <= self.settings.still_speed for v in values)

    def _moves(self) -> int:
        with self._moves_lock:
            return self._moves_heard

    def on_antenna(self, angle: object) -> list[Action]:
        """A pan unit's state report (rad)."""
        if not self.pointing.on_antenna(angle):
            return self._problems(Problem('bad_antenna_state', 'non-finite antenna state ignored'))
        return []

    def on_command(self, cmd: Command, now: float) -> list[Action]:
        """A command seen on ``cmd_motion`` at ``now`` (s)."""
        self._now = now
        return self._problems(*self.pointing.on_command(cmd, now, self.in_scan))

    def on_motion_result(self, report: TurnReport, now: float) -> list[Action]:
        """The motion executor's report of a window (``motion_result``) at ``now`` (s)."""
        self._now = now
        return self._problems(*self.pointing.on_report(report, now))

    def executor_reports(self, present: bool) -> list[Action]:
        """Whether a motion executor that reports its windows is there now (the node asks
        the graph): base pointing then waits for the report of each turn. An event like the
        others (no actions of its own), so a worker can serialise it behind a read."""
        self.pointing.reports_expected(present)
        return []

    def tick(self, now: float) -> list[Action]:
        """One read period at ``now`` (s): the next read, a pointing step, or a probe."""
        self._now = now
        out: list[Action] = []
        if not self.in_scan:
            if not self._may_start(now):
                self._probe(out)
                return self._problems(*out)
            self.pointing.scan_started()
            self.scanner.start()
            self._broken = ''
        else:
            why = self._broken or self._scan_broken()
            if why:
                self._abort(why, 'aborted_scans', now, out)
                return self._problems(*out)
        if self._held is not None:
            self._finish_held(now, out)
            return self._problems(*out)
        if self._pending is None:
            slot = self.scanner.next_read()
            if slot is None:
                return out
            self._pending = slot
            new_angle = slot.index == 0 or self._last_angle != slot.angle
            self._last_angle = slot.angle
            if new_angle:
                out += self.pointing.aim(slot.angle, now, slot.scan_id)
        slot = self._pending
        out += self.pointing.step(now, slot.scan_id)
        status = self.pointing.check(now)
        self._waiting = status == PointStatus.WAIT
        if status == PointStatus.WAIT:
            return self._problems(*out)
        if status == PointStatus.TIMED_OUT:
            self._abort(f'{self.pointing.what} did not reach {slot.angle:.4f} rad within '
                        f'{self.settings.pan_timeout:g} s', self.pointing.timeout_counter,
                        now, out)
            return self._problems(*out)
        self._pending = None
        moves = self._moves()
        result = self._read(slot, now)
        if self.settings.scan_when_still and self._moves() != moves:
            # The base moved while this read was made: the read and the rest of the scan fail.
            self._pending = slot
            self._abort('robot moved during the scan', 'aborted_scans', now, out)
            return self._problems(*out)
        if self.pointing.holds_last_read and slot.index == slot.count - 1:
            # The scan ends with the robot back at its original heading.
            self._held = (slot, result)
            out += self.pointing.finish(now, slot.scan_id)
            self._finish_held(now, out)
            return self._problems(*out)
        self._publish(slot, result, out)
        if slot.index == slot.count - 1:
            self._scan_done(now, out)
        return self._problems(*out)

    # --- health ---

    def status(self, now: float) -> tuple[str, str]:
        """(level, message) for /diagnostics at ``now`` (s)."""
        try:
            h = self.backend.health()
            connected, last_error = bool(h.connected), h.last_error
        except Exception as err:
            connected, last_error = False, f'health failed: {err!r}'
        if not connected:
            return ERROR, f'reader not connected: {last_error}'
        window = self.settings.failure_window
        failing = self._failures.failing_for(now, window)
        if failing is not None:
            return ERROR, (f'every read failed for {failing:.1f} s '
                           f'({self._failures.count} reads): {self._failures.error}')
        if 0.0 <= now - self._problem_at <= window:
            return WARN, f'recent problem: {self._problem}'
        if self.in_scan and self._waiting:
            return OK, self.pointing.waiting
        if self.in_scan:
            return OK, 'scanning'
        return OK, ('waiting for the robot to stand still' if self.settings.scan_when_still
                    else 'between scans')

    def extra(self, now: float) -> dict[str, object]:
        """Values for /diagnostics."""
        out: dict[str, Any] = {'scans_per_minute': self.rate.per_minute(now),
                               'failed_reads_in_a_row': self._failures.count}
        out.update(self.pointing.extra())
        return out

    # --- internals ---

    def _problems(self, *actions: Action) -> list[Action]:
        """Pass ``actions`` through, remembering when a problem was last counted (WARN)."""
        for a in actions:
            if isinstance(a, Problem):
                self._problem_at, self._problem = self._now, a.message
        return list(actions)

    def _may_scan(self) -> bool:
        return self._connected() and self._motion_allows_scans()

    def _motion_allows_scans(self) -> bool:
        return not self.settings.scan_when_still or (self._odom_seen and self._still)

    def _may_start(self, now: float) -> bool:
        return self._may_scan() and self.pointing.may_start(now)

    def _scan_broken(self) -> str:
        if not self._connected():
            return 'reader disconnected'
        return self.pointing.broken(self._may_scan())

    def _probe(self, out: list[Action]) -> None:
        """Give a lost reader its chance to reconnect, and say that it is lost.

        Only backends with a device reconnect; they keep their own backoff, so calling this
        every period costs nothing until an attempt is due.
        """
        reconnect = getattr(self.backend, 'reconnect', None)
        if reconnect is None or self._connected():
            return
        try:
            reconnect()
        except Exception as err:
            out.append(Problem('probe_errors', f'reconnect probe failed: {err!r}'))
        if not self._connected():
            try:
                why = self.backend.health().last_error
            except Exception as err:
                why = repr(err)
            out.append(Alarm(f'reader not connected, no scans: {why}'))

    def _read(self, slot: ReadSlot, now: float) -> ReadResult:
        try:
            result = self.backend.read(slot.intensity_db, slot.angle)
            if not isinstance(result, ReadResult):
                raise TypeError(f'backend returned {type(result).__name__}')
        except Exception as err:
            result = ReadResult.failed(f'backend error: {err!r}')
        self._failures.add(result.status == ReadStatus.OK, now, result.error)
        if self.target and result.status == ReadStatus.OK and result.found \
                and not self._is_target(result.epc):
            result = result.without_tag()
        return result

    def _is_target(self, epc: str) -> bool:
        try:
            return normalise_epc(epc) == self.target
        except ValueError:
            return False

    def _publish(self, slot: ReadSlot, result: ReadResult, out: list[Action],
                 expected: bool = False) -> None:
        if result.status == ReadStatus.OK and result.found and not result.epc:
            # A found read names its tag: the reads' contract.
            result = ReadResult.failed('backend reported a found tag without an EPC')
        out.append(PublishRead(slot, result))
        out.append(Count('reads'))
        if result.status != ReadStatus.OK and not expected:
            out.append(Problem('failed_reads', f'read failed: {result.error}'))

    def _abort(self, why: str, counter: str, now: float, out: list[Action],
               expected: bool = False) -> None:
        """Publish the rest of the scan in progress as failed reads; ``expected`` aborts (the
        node asked for them) are counted, not problems."""
        scan_id = self._pending.scan_id if self._pending is not None \
            else self._held[0].scan_id if self._held is not None else self.scanner.scan_id or 0
        rest = ([self._pending] if self._pending is not None else []) + self.scanner.abort()
        if self._held is not None:
            rest.append(self._held[0])
        self._pending = None
        self._held = None
        self._broken = ''
        self._last_angle = None
        self._waiting = False
        if counter == self.pointing.timeout_counter:
            # The antenna never got there: as good as a failed read (unlike motion, which
            # aborts scans in normal operation).
            self._failures.add(False, now, why)
        out += self.pointing.aborted(now, scan_id)
        self.pointing.reset()
        for slot in rest:
            self._publish(slot, ReadResult.failed(why), out, expected)
        out.append(Count(counter) if expected else Problem(counter, f'scan aborted: {why}'))

    def _finish_held(self, now: float, out: list[Action]) -> None:
        """Publish the held last read once the robot is back at the scan's heading."""
        out += self.pointing.step(now, self._held[0].scan_id)
        status = self.pointing.check(now)
        self._waiting = status == PointStatus.WAIT
        if status == PointStatus.WAIT:
            return
        slot, result = self._held
        self._held = None
        if status == PointStatus.TIMED_OUT:
            result = ReadResult.failed(f'robot did not turn back to its heading within '
                                       f'{self.settings.pan_timeout:g} s')
            out.append(Problem(self.pointing.timeout_counter, result.error))
        self.pointing.reset()
        self._last_angle = None
        self._publish(slot, result, out)
        self._scan_done(now, out)

    def _scan_done(self, now: float, out: list[Action]) -> None:
        out.append(Count('scans'))
        self.rate.add(now)
        self.pointing.scan_done(now)


__all__ = ['Action', 'Alarm', 'BasePointing', 'Command', 'Count', 'ERROR', 'finite_number',
           'FixedPointing', 'make_pointing', 'MOVE', 'OK', 'PanPointing', 'Pointing',
           'PointAntenna', 'Problem', 'PublishRead', 'ReaderCore', 'Settings', 'STOP',
           'TurnBase', 'TurnReport', 'WARN']
