"""What the motion executor decides (ROS-free): which windows it executes, how, when it stops.

:class:`ExecutorCore` takes events (a command with its stamp and its writer, a change in the
liveliness of the command writers, an odometry pose, a clock tick, shutdown) and returns
actions: a :class:`Velocity` to send on ``cmd_vel``, a :class:`Result` saying what a window
came to, and :class:`Note` s the node turns into counters, log lines and /diagnostics.

Which commands it executes (the base's contract of docs/nodes.md, unchanged):

- a MOVE is executed only if it is stamped neither longer ago than ``max_command_age`` nor
  further ahead than ``max_future``, its window is not over yet, its duration is positive,
  finite and at most ``max_window``, its heading is finite and within [-pi, pi], its distance
  finite and >= 0, and odometry is fresh. Anything else is refused, counted and reported as a
  REFUSED result; a refused command never cancels the window in progress. STOP is always
  obeyed, at once.
- a window runs from its stamp (or from ``now`` when stamped a little ahead) to stamp +
  duration: it ends when its commander expects it to, however late it was delivered.
- when the last live writer of the command topic is lost the robot stands still at once and
  the window is paused, not dropped: a writer alive again before its end lets it go on.
- two writers that both command drives within ``conflict_window`` are two commanders: ERROR.
  Heading-only MOVEs (the reader's base pointing) and STOPs make no writer a commander.

How a window is executed, closed loop on odometry: turn in place until the turn executed
(summed from odometry) is within ``heading_tolerance`` of the commanded heading, then drive
until the distance made good along the commanded direction is within ``distance_tolerance``
of the commanded distance, steering to hold that direction (``heading_gain``). Each speed
follows a trapezoidal profile: it ramps up by at most ``*_accel * dt`` per tick, never exceeds
the speed from which the robot can still stop in what is left (``sqrt(2 a e)``), nor what one
tick can cover (``e / dt``), so the motion ends on its mark without overshoot when the base
follows the command, and settles with a small error when it does not. ``dt`` is the time since
the last tick (at least ``1 / rate_hz``, at most ``odom_timeout``): an executor whose ticks come
late (a loaded computer, a simulated clock that runs ahead) ramps as fast per second as an
on-time one and covers in one command no more than what is left over the longer wait.

Zero velocity at once on STOP, when a window is done, when its duration runs out, when
odometry goes stale (no pose for ``odom_timeout``: the window is aborted, never executed
blind), when the commander is lost, and at shutdown; and for ``idle_zero_ticks`` ticks after,
so a lost message cannot leave a base moving until its own command timeout.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math

from rfid_core.kinematics import Pose2D
from rfid_core.settings import setting, validate
from rfid_core.units import wrap_angle

# Command kinds, as the node maps MotionCommand.mode onto them.
STOP = 'stop'
MOVE = 'move'

# Status levels, as the node maps them onto DiagnosticStatus.
OK = 'ok'
WARN = 'warn'
ERROR = 'error'

# Kinds of note.
COUNT = 'count'      # something normal happened: count it
PROBLEM = 'problem'  # an input was refused or a fault survived: count it, warn (throttled)
INFO = 'info'        # a log line
ALERT = 'alert'      # an error log line, once per onset of the condition

# What a window came to (Result.status), as the node maps them onto MotionResult.
DONE = 'done'
ABORTED = 'aborted'
REFUSED = 'refused'

# Why (Result.reason).
NONE = 'none'
STOPPED = 'stop'                 # a STOP came
REPLACED = 'replaced'            # a new MOVE replaced the window
DURATION = 'duration'            # the window's duration ran out first
ODOM_STALE = 'odom stale'        # odometry stopped coming
COMMANDER_LOST = 'commander lost'  # no live writer of the commands until the window's end
SHUTDOWN = 'shutdown'
INVALID = 'invalid'              # the command was refused (see the message)
SAFETY = 'safety stop'           # the safety input said stop
ODOM_JUMP = 'odom jump'          # odometry moved further in one step than the base can
NOT_FOLLOWING = 'not following'  # the base does not follow the commands (stuck, inverted)
NO_BASE = 'no base'              # nothing on cmd_vel takes the executor's commands

# Phases of a window.
TURN = 'turn'
DRIVE = 'drive'
SETTLE = 'settle'   # on the mark by the commands: zero until odometry shows it standing


@dataclass(frozen=True)
class ExecutorConfig:
    """Acceptance limits (s, on the clock of stamps and ``now``) and motion limits: the
    motion executor's parameters are these fields (``rfid_ros.settings_params``)."""

    rate_hz: float = setting(
        20.0, 'cmd_vel messages per second while a window runs.', 1.0, 200.0)
    max_linear_speed: float = setting(0.25, 'Top forward speed (m/s).', 1e-3, 5.0)
    max_angular_speed: float = setting(1.0, 'Top turn rate (rad/s).', 1e-3, 10.0)
    linear_accel: float = setting(
        0.5, 'Forward acceleration and deceleration limit (m/s^2).', 1e-3, 50.0)
    angular_accel: float = setting(
        2.0, 'Angular acceleration and deceleration limit (rad/s^2).', 1e-3, 100.0)
    heading_tolerance: float = setting(
        0.01, 'The turn is done within this of the commanded heading (rad).', 1e-4, 0.5)
    distance_tolerance: float = setting(
        0.005, 'The drive is done within this of the commanded distance (m).', 1e-4, 0.5)
    heading_gain: float = setting(
        2.0, 'Turn rate per radian of heading error while driving (1/s).', 0.01, 50.0)
    odom_timeout: float = setting(
        0.5, 'Odometry older than this is stale (s, node clock): the window is aborted and '
        'MOVEs are refused until it comes again.', 0.01, 60.0)
    response_delay: float = setting(
        0.0, 'How long a velocity command takes to show in odometry beyond the age of its '
        'stamp (s): the finish allows for it (predicts that far ahead, slows the last bit '
        'down). 0: only the measured age of odometry. In simulation the bringup sets 10 ms '
        'of wall clock times the real-time factor.', 0.0, 2.0)
    max_window: float = setting(
        15.0, 'Longest command duration accepted (s): no single command drives for longer '
        "without a fresh one (longer than the planner's window, 10 s by default).",
        0.1, 3600.0)
    max_command_age: float = setting(
        1.0, 'Commands stamped longer ago than this (s, node clock) are refused as stale. In '
        'simulation the bringup sets it to 1 s of wall clock times the real-time factor. '
        'A command whose window is already over is refused whatever its age.', 0.0, 3600.0)
    max_future: float = setting(
        0.5, 'Commands stamped further ahead than this (s) are refused.', 0.0, 60.0)
    conflict_window: float = setting(
        30.0, 'Two writers that each commanded a drive (MOVE with distance > 0) within this '
        'long (s) are two commanders: ERROR on /diagnostics.', 0.1, 3600.0)
    follow_timeout: float = setting(
        1.0, 'A window ends aborted at ERROR when, over this long (s, node clock), the base '
        'made less than a quarter of the turn or drive commanded (stuck, inverted, another '
        'type on cmd_vel), or when nothing on cmd_vel takes its commands for this long. '
        'In simulation the bringup sets it to 1 s of wall clock times the real-time '
        'factor.', 0.1, 60.0)
    idle_zero_ticks: int = setting(
        3, 'Zero velocities sent after a window ends (one per tick), so one lost message '
        'cannot leave the base moving until its own timeout.', 0, 100)
    # False in a dry run: the base is not commanded (the node's dry_run, not a parameter)
    check_progress: bool = True

    def __post_init__(self) -> None:
        validate(self)
        if self.odom_timeout < 1.0 / self.rate_hz:
            raise ValueError(f'odom_timeout ({self.odom_timeout:g} s) must be at least one '
                             f'tick (1 / rate_hz = {1.0 / self.rate_hz:g} s)')

    @property
    def dt(self) -> float:
        """One tick (s)."""
        return 1.0 / self.rate_hz

    @property
    def max_stamp_age(self) -> float:
        """Odometry stamped longer ago than this (s) is stale: ``odom_timeout``, or
        ``max_command_age`` where that is longer (it is how far the clock of stamps may lag
        ``now``, which a simulation scales by its real-time factor)."""
        return max(self.odom_timeout, self.max_command_age)

    @property
    def max_stamp_lead(self) -> float:
        """Odometry stamped further ahead of ``now`` than this (s) is stale."""
        return max(self.odom_timeout, self.max_future)


def on_simulated_clock(real_time_factor: float) -> dict[str, float]:
    """The executor's settings for a node clock that runs ``real_time_factor`` times as fast
    as the wall (a simulator's ``/clock``). What delays a message or a tick is wall-clock (the
    middleware, the threads' turns), so each allowance for a delay is that many times as long
    on the simulated clock: a command's age (1 s of wall) and the progress a base must show
    (1 s). Not odometry's age (``odom_timeout``): the executor steers on odometry, and a
    window it aborts for stale odometry is the safe side. At 1 they are the defaults. A
    factor that is not a finite number > 0 gives no settings: the simulator refuses it, with
    its reason, and the system does not start."""
    try:
        k = float(real_time_factor)
    except (TypeError, ValueError):
        return {}
    if not (math.isfinite(k) and k > 0.0):
        return {}
    d = ExecutorConfig()
    return {'max_command_age': min(3600.0, d.max_command_age * k),
            'follow_timeout': min(60.0, max(d.follow_timeout, d.follow_timeout * k))}


# Odometry twist beyond this many times the limits (plus a little) is not believed: a base
# cannot move that fast, and the finish would extrapolate the pose by it.
TWIST_FACTOR = 2.0
TWIST_SLACK = (0.1, 0.2)          # m/s, rad/s
# A pose step between two odometry messages beyond this many times what the limits allow in
# the time between them, plus a little (noise, a tick's jitter), is a jump (a reset, a
# second source): a window is never followed on it.
JUMP_FACTOR = 2.0
JUMP_SLACK = (0.05, 0.1)          # m, rad
# Progress: over ``follow_timeout`` the base must make at least this share of what the
# commands asked for (a lagging base makes most of it; a stuck or inverted one none), once
# they asked for at least MIN_ASKED (m in a drive, rad in a turn).
FOLLOW_RATIO = 0.25
MIN_ASKED = (0.05, 0.1)
# ERROR on /diagnostics this long (s) after a window failed for a fault of the base or its
# odometry (jump, not following, no base), unless a window is done since.
FAULT_HOLD = 10.0


@dataclass(frozen=True)
class Command:
    """One command as the executor reads it (ROS-free)."""

    kind: str                 # STOP, MOVE or anything else (refused)
    stamp: float              # s, on the executor's clock
    heading: float = 0.0
    distance: float = 0.0
    duration: float = 0.0
    writer: bytes = b''       # the writer's identity; empty: unknown
    scan_id: int = 0


@dataclass(frozen=True)
class Note:
    """Something the node must count, log or report."""

    kind: str      # COUNT, PROBLEM, INFO or ALERT
    counter: str
    message: str = ''


@dataclass(frozen=True)
class Velocity:
    """A command for the base: m/s forward, rad/s CCW."""

    linear: float
    angular: float


@dataclass(frozen=True)
class Result:
    """What one window came to."""

    status: str          # DONE, ABORTED or REFUSED
    reason: str          # NONE for DONE, else why
    message: str
    heading: float       # commanded (the command's values as they came, NaN included)
    distance: float
    duration: float
    stamp: float         # the command's stamp
    scan_id: int
    turned: float = 0.0  # executed turn (rad, from odometry)
    driven: float = 0.0  # executed distance along the commanded direction (m)
    elapsed: float = 0.0  # from the window's start to its end (s)


def profile(error: float, previous: float, top: float, accel: float, dt: float,
            settle: float | None = None) -> float:
    """The speed towards ``error`` (signed; what is left), from ``previous``: at most ``top``,
    ramped by ``accel * dt``, slow enough to stop in what is left, and covering at most what
    is left in ``settle`` seconds (one tick by default; longer where the base's feedback lags,
    which keeps a delayed loop from overshooting and oscillating). Zero for no error."""
    if error == 0.0:
        return 0.0
    sign = 1.0 if error > 0.0 else -1.0
    left = abs(error)
    speed = min(top, max(0.0, previous * sign) + accel * dt, math.sqrt(2.0 * accel * left),
                left / max(dt, settle or dt))
    return sign * max(0.0, speed)


@dataclass
class Window:
    """A window being executed."""

    cmd: Command
    start: float
    end: float
    start_pose: Pose2D
    phase: str = TURN
    turned: float = 0.0
    last_yaw: float = 0.0
    drive_start: Pose2D | None = None
    paused: bool = False
    finishing: bool = False  # the last command covers what is left in one tick
    settle_since: float = math.inf
    linear: float = 0.0    # last commanded
    angular: float = 0.0
    asked: float = 0.0     # the motion commanded so far along the phase's axis (m or rad)
    progress: deque = field(default_factory=deque)  # (time, phase, asked, made, speed)
    base_wait: float | None = None  # since when it waits for a base on cmd_vel

    @property
    def direction(self) -> float:
        """The direction to drive in, in the odometry frame."""
        return wrap_angle(self.start_pose.yaw + self.cmd.heading)

    def driven(self, pose: Pose2D) -> float:
        """Distance made good along the commanded direction since the drive began."""
        if self.drive_start is None:
            return 0.0
        d = self.direction
        return ((pose.x - self.drive_start.x) * math.cos(d)
                + (pose.y - self.drive_start.y) * math.sin(d))


@dataclass
class _Odom:
    pose: Pose2D | None = None
    at: float = -math.inf      # when it came (executor's clock)
    age: float = 0.0           # how old it was then (its stamp to its arrival, s)
    stamp: float | None = None  # its stamp (None: unknown)
    linear: float = 0.0        # the base's measured speeds then
    angular: float = 0.0


class WriterTracks:
    """Writer identities from publication sequence numbers (rclpy on Jazzy gives a
    subscription no publisher GID, but each writer numbers its messages 1, 2, 3...).

    A message whose number continues a track (the track's last number + 1, else the largest
    last number below it: a message lost in between) belongs to that writer; ties go to the
    track whose last message was of the same kind (drive or not), the way a planner and the
    reader's turns differ. Tracks silent for ``expiry`` are forgotten.
    """

    def __init__(self, expiry: float) -> None:
        self.expiry = expiry
        self._tracks: dict[int, tuple[int, float, bool]] = {}  # id: (last, time, drove)
        self._next = 0

    def identify(self, sequence: int | None, now: float, drive: bool) -> bytes:
        """The identity of the writer of a message numbered ``sequence`` (None: unknown)."""
        if sequence is None:
            return b''
        self.forget_silent(now)
        below = [(last, last == sequence - 1, drove == drive, track)
                 for track, (last, _, drove) in self._tracks.items() if last < sequence]
        if below:
            _, _, _, track = max(below, key=lambda b: (b[1], b[0], b[2]))
        else:
            track = self._next
            self._next += 1
        self._tracks[track] = (sequence, now, drive)
        return f'writer {track}'.encode()

    def forget_silent(self, now: float) -> None:
        for track in [t for t, (_, at, _) in self._tracks.items() if now - at > self.expiry]:
            del self._tracks[track]

    def clear(self) -> None:
        self._tracks.clear()

    def __len__(self) -> int:
        return len(self._tracks)


Action = Velocity | Result | Note

_ZERO = Velocity(0.0, 0.0)


class ExecutorCore:
    """The executor's decisions (see the module doc)."""

    def __init__(self, config: ExecutorConfig | None = None) -> None:
        self.config = config or ExecutorConfig()
        self.window: Window | None = None
        self.commander_lost = False
        self.writers_alive = 0
        self.rejected = 0
        self.results: dict[str, int] = {}
        self.last_result: Result | None = None
        self._odom = _Odom()
        self._zero_ticks = 0
        self._drivers: dict[bytes, float] = {}
        self._conflict = False
        self._shut = False
        self.lag = 0.0  # s: how late odometry has come lately (see odom())
        self._last_tick = -math.inf
        self._interval = self.config.dt  # s between the last two ticks (see tick())
        self.tracks = WriterTracks(self.config.conflict_window)
        self.writers_lost = 0  # writers whose liveliness lapsed (killed or hung), not removed
        self.safety_stop: str | None = None  # why the safety input holds the robot, or None
        self.base_problem: str | None = None  # why nothing on cmd_vel takes the commands
        self.peer_problem: str | None = None  # a second executor in the namespace
        self.odom_frame_problem: str | None = None
        self._fault: tuple[str, float] | None = None  # the last fault of base or odometry

    # --- state -----------------------------------------------------------------------------

    @property
    def pose(self) -> Pose2D | None:
        """The last odometry pose."""
        return self._odom.pose

    @property
    def busy(self) -> bool:
        """True while a window is in progress (paused or not)."""
        return self.window is not None

    @property
    def moving(self) -> bool:
        """True while a window is being executed (not paused)."""
        return self.window is not None and not self.window.paused

    def odom_fresh(self, now: float) -> bool:
        """Odometry came within ``odom_timeout`` (and not from the future of ``now`` by
        more than that), and its stamp says it is recent (see :meth:`stamp_fresh`)."""
        o = self._odom
        return (o.pose is not None and abs(now - o.at) <= self.config.odom_timeout
                and (o.stamp is None or self.stamp_fresh(o.stamp, now)))

    def stamp_fresh(self, stamp: float, now: float) -> bool:
        """An odometry stamp neither older than ``max_stamp_age`` nor further ahead than
        ``max_stamp_lead``: freshness by the stamp, not by arrival (a base that replays old
        poses, or stamps 0, is not fresh however often it publishes)."""
        c = self.config
        return -c.max_stamp_lead <= now - stamp <= c.max_stamp_age

    @property
    def commanders(self) -> int:
        """Writers that commanded a drive within the last ``conflict_window``."""
        return len(self._drivers)

    @property
    def conflict(self) -> bool:
        """True while more than one commander drives the robot."""
        return self._conflict

    def status(self, now: float) -> tuple[str, str]:
        """(level, message) of the executor now."""
        if self._conflict:
            return ERROR, (f'{self.commanders} writers command drives on cmd_motion '
                           '(two planners?)')
        if self.peer_problem:
            return ERROR, self.peer_problem
        if self.base_problem and (self.busy or self._recent_fault(now)):
            return ERROR, self.base_problem
        if self._recent_fault(now):
            return ERROR, self._fault[0]
        if self.safety_stop:
            return WARN, f'safety stop: {self.safety_stop}'
        if self.base_problem:
            return WARN, self.base_problem
        if self.commander_lost:
            return WARN, 'stopped: no live writer of cmd_motion'
        if self.window is not None and self.window.paused:
            return WARN, ('window paused: a writer of cmd_motion lost its liveliness (killed '
                          'or hung)')
        if self.odom_frame_problem:
            return WARN, self.odom_frame_problem
        if not self.odom_fresh(now):
            return WARN, 'no fresh odometry: every MOVE is refused'
        if self.rejected:
            return WARN, 'rejected commands (see last_problem)'
        if self.window is None:
            return OK, 'standing still'
        return OK, f'executing a window ({self.window.phase})'

    def writer_of(self, sequence: int | None, kind: str, distance: float, now: float) -> bytes:
        """The identity of the writer of a command numbered ``sequence`` by its writer."""
        self.tracks.expiry = self.config.conflict_window
        drive = kind == MOVE and isinstance(distance, float) and distance > 0.0
        return self.tracks.identify(sequence, now, drive)

    def _recent_fault(self, now: float) -> bool:
        return self._fault is not None and now - self._fault[1] <= FAULT_HOLD

    # --- events ----------------------------------------------------------------------------

    def odom(self, pose: Pose2D | None, now: float, stamp: float | None = None,
             linear: float = 0.0, angular: float = 0.0) -> list[Action]:
        """An odometry pose arrived at ``now`` (None: a message with non-finite values),
        measured at ``stamp`` (None: now) while the base moved at ``linear``/``angular``.

        A pose that arrives late is extrapolated by the base's measured speeds over its age
        (at most ``odom_timeout``): under load odometry lags by several ticks, and a robot
        braking on an old pose overshoots by speed times lag.
        """
        values = (linear, angular, now) if stamp is None else (linear, angular, now, stamp)
        if (pose is None or not all(math.isfinite(v) for v in (pose.x, pose.y, pose.yaw))
                or not all(math.isfinite(v) for v in values)):
            return [Note(PROBLEM, 'bad_odometry', 'odometry with non-finite values ignored')]
        c = self.config
        actions: list[Action] = []
        if (abs(linear) > TWIST_FACTOR * c.max_linear_speed + TWIST_SLACK[0]
                or abs(angular) > TWIST_FACTOR * c.max_angular_speed + TWIST_SLACK[1]):
            # Not what a base within the limits can do: the pose alone is used.
            actions.append(Note(PROBLEM, 'bad_odometry_twist',
                                f'odometry twist ({linear:g} m/s, {angular:g} rad/s) beyond '
                                f'{TWIST_FACTOR:g} x the limits: ignored, the pose is used'))
            linear = angular = 0.0
        if stamp is not None and not self.stamp_fresh(stamp, now) and now > 0.0:
            # (now == 0: a node on simulated time before its first clock message.)
            actions.append(Note(PROBLEM, 'stale_odometry_stamps',
                                f'odometry stamped {now - stamp:.2f} s before now (fresh: '
                                f'-{c.max_stamp_lead:g} to {c.max_stamp_age:g} s): stale, '
                                'no window is executed on it'))
        jump = self._jump(pose, now, stamp)
        w = self.window
        if w is not None:
            w.turned += wrap_angle(pose.yaw - w.last_yaw)
            w.last_yaw = pose.yaw
        age = 0.0 if stamp is None else min(max(0.0, now - stamp), c.odom_timeout)
        self._odom = _Odom(pose, now, age, stamp, linear, angular)
        # The loop's delay, from how late odometry comes: up at once, down slowly.
        self.lag = max(age, 0.98 * self.lag)
        if jump is not None:
            if w is None:
                actions.append(Note(PROBLEM, 'odom_jumps', jump))
            else:
                actions += self._fail(ODOM_JUMP, 'odom_jumps', f'{jump}: window aborted', now)
        return actions

    def _jump(self, pose: Pose2D, now: float, stamp: float | None) -> str | None:
        """Why the step from the last pose to ``pose`` is a jump, or None."""
        c = self.config
        prev = self._odom
        if prev.pose is None:
            return None
        # The longer of the times between the messages by arrival and by stamp, within a
        # stale gap: lenient with odometry that comes in bursts or with coarse stamps.
        spans = [now - prev.at]
        if stamp is not None and prev.stamp is not None:
            spans.append(stamp - prev.stamp)
        span = min(max(0.0, *spans), c.odom_timeout)
        step = math.hypot(pose.x - prev.pose.x, pose.y - prev.pose.y)
        turn = abs(wrap_angle(pose.yaw - prev.pose.yaw))
        most_step = JUMP_FACTOR * c.max_linear_speed * span + JUMP_SLACK[0]
        most_turn = JUMP_FACTOR * c.max_angular_speed * span + JUMP_SLACK[1]
        if step > most_step:
            return (f'odometry jumped {step:.3f} m in {span:.3f} s (at most {most_step:.3f} m '
                    'at the limits)')
        if turn > most_turn:
            return (f'odometry jumped {turn:.3f} rad in {span:.3f} s (at most '
                    f'{most_turn:.3f} rad at the limits)')
        return None

    def _fail(self, reason: str, counter: str, message: str, now: float) -> list[Action]:
        """End the window at ERROR for a fault of the base or its odometry."""
        self._fault = (message, now)
        return [_ZERO, Note(ALERT, counter, message)] + self._finish(ABORTED, reason, message,
                                                                    now)

    def safety(self, stop: bool, why: str, now: float) -> list[Action]:
        """The safety input said stop (latched until it says go) or go."""
        if not stop:
            was = self.safety_stop
            self.safety_stop = None
            return [Note(INFO, 'safety_releases', 'safety stop released')] if was else []
        onset = self.safety_stop is None
        self.safety_stop = why
        actions: list[Action] = [_ZERO]
        if onset:
            actions.append(Note(PROBLEM, 'safety_stops', f'safety stop: {why}'))
        return actions + self._finish(ABORTED, SAFETY, f'safety stop: {why}', now)

    def base(self, problem: str | None) -> list[Action]:
        """What the graph says of cmd_vel: None when a subscriber takes the executor's
        commands, else why not (no subscriber, one of another type)."""
        # Said (and counted) when it matters: while a window must drive. Idle, the status
        # says it (WARN), and a node that starts before its base is no problem.
        onset = problem is not None and problem != self.base_problem and self.busy
        self.base_problem = problem
        return [Note(PROBLEM, 'no_base', problem)] if onset else []

    def peers(self, problem: str | None) -> list[Action]:
        """What the graph says of other executors: None, or a second one in the
        namespace."""
        onset = problem is not None and problem != self.peer_problem
        self.peer_problem = problem
        return [Note(ALERT, 'second_executors', problem)] if onset else []

    def command(self, cmd: Command, now: float) -> list[Action]:
        """A command arrived at ``now``: execute it or refuse it."""
        if cmd.kind == STOP:
            actions: list[Action] = [_ZERO, Note(COUNT, 'stop_commands')]
            actions += self._finish(ABORTED, STOPPED, 'a STOP came', now)
            return actions
        reason = self.refusal(cmd, now)
        if reason is not None:
            # An unsafe command is never executed, and does not cancel the window in progress.
            self.rejected += 1
            return [Note(PROBLEM, 'rejected_commands', reason),
                    self._count(Result(REFUSED, INVALID, reason, cmd.heading, cmd.distance,
                                       cmd.duration, cmd.stamp, cmd.scan_id))]
        actions = self._finish(ABORTED, REPLACED, 'replaced by a new command', now)
        start = min(cmd.stamp, now)
        pose = self._odom.pose
        assert pose is not None  # refusal() saw fresh odometry
        self.window = Window(cmd, start, start + cmd.duration, pose, last_yaw=pose.yaw,
                             paused=self.commander_lost)
        actions.append(Note(COUNT, 'move_commands'))
        if cmd.distance > 0.0:
            actions += self._drive(cmd.writer, now)
        return actions

    def refusal(self, cmd: Command, now: float) -> str | None:
        """Why ``cmd`` (not a STOP) is refused at ``now``, or None."""
        c = self.config
        if cmd.kind != MOVE:
            return f'unknown command mode {cmd.kind!r}'
        if not math.isfinite(cmd.stamp):
            return f'command stamp {cmd.stamp} refused'
        age = now - cmd.stamp
        if age > c.max_command_age:
            return f'stale command ({age:.2f} s old, max_command_age {c.max_command_age:g} s)'
        if -age > c.max_future:
            return (f'command stamped {-age:.2f} s in the future (max_future '
                    f'{c.max_future:g} s)')
        if not (math.isfinite(cmd.duration) and cmd.duration > 0.0):
            return f'command duration {cmd.duration} refused'
        if cmd.duration > c.max_window:
            return (f'command duration {cmd.duration:g} s longer than max_window '
                    f'{c.max_window:g} s')
        if cmd.stamp + cmd.duration <= now:
            return f'stale command (its window ended {age - cmd.duration:.2f} s ago)'
        if not (math.isfinite(cmd.heading) and abs(cmd.heading) <= math.pi + 1e-9):
            return f'command heading {cmd.heading} refused (finite, within [-pi, pi])'
        if not (math.isfinite(cmd.distance) and cmd.distance >= 0.0):
            return f'command distance {cmd.distance} refused (finite, >= 0)'
        if self._shut:
            return 'shutting down'
        if self.safety_stop:
            return f'safety stop active ({self.safety_stop})'
        if not self.odom_fresh(now):
            return (f'no fresh odometry (none for {now - self._odom.at:.2f} s, odom_timeout '
                    f'{c.odom_timeout:g} s): a window is never executed blind')
        return None

    def liveliness(self, alive_count: int, alive_change: int, not_alive_count: int = 0,
                   not_alive_change: int = 0) -> list[Action]:
        """The number of live command writers changed: stand still when the last one is
        lost, and pause the window when any writer's liveliness lapses (killed or hung):
        which writer it was is not told (DDS does not say through rmw), and a window must
        never outlive its own commander. The paused window goes on only if every lapsed
        writer is alive again before its end (a hung one resumed); a writer that comes or
        goes cleanly changes nothing."""
        self.writers_alive = alive_count
        self.writers_lost = max(0, not_alive_count)
        actions: list[Action] = []
        if not_alive_change > 0 and alive_count > 0 and self.window is not None:
            self._pause(self.window)
            actions += [_ZERO, Note(PROBLEM, 'writers_lapsed',
                                    'a writer of cmd_motion lost its liveliness (killed or '
                                    'hung): the window is paused')]
        elif (alive_change > 0 and not_alive_count <= 0 and self.window is not None
              and self.window.paused and not self.commander_lost):
            self.window.paused = False
            actions.append(Note(INFO, 'writers_back', 'every writer of cmd_motion is alive '
                                'again: the window goes on until its end'))
        if alive_change < 0:
            # Which writer went is not known: forget every commander.
            self._drivers.clear()
            self.tracks.clear()
            if self._conflict:
                self._conflict = False
                actions.append(Note(INFO, 'conflicts_cleared',
                                    'a writer of cmd_motion is gone: commanders forgotten'))
        if alive_count == 0 and alive_change < 0:
            self.commander_lost = True
            if self.window is not None:
                self._pause(self.window)
            actions += [_ZERO, Note(PROBLEM, 'commanders_lost',
                                    'last live writer of cmd_motion lost: robot stopped')]
        elif alive_count > 0 and self.commander_lost:
            self.commander_lost = False
            resumed = self.window is not None and not_alive_count <= 0
            if resumed:
                self.window.paused = False
            actions.append(Note(INFO, 'commanders_back', 'a live writer of cmd_motion is back'
                                + (': the window goes on until its end' if resumed else '')))
        return actions

    def tick(self, now: float) -> list[Action]:
        """The clock ticked: the velocity to send now (if any) and what ended."""
        c = self.config
        since = now - self._last_tick
        self._interval = min(max(c.dt, since), c.odom_timeout) if math.isfinite(since) else c.dt
        self._last_tick = now
        actions: list[Action] = list(self._expire(now))
        w = self.window
        if w is None:
            if self._zero_ticks > 0:
                self._zero_ticks -= 1
                actions.append(_ZERO)
            return actions
        if now >= w.end - 1e-9:
            if w.paused:
                return actions + [_ZERO] + self._finish(
                    ABORTED, COMMANDER_LOST, 'no live writer of cmd_motion until the end of '
                    'the window' if self.commander_lost else 'a writer of cmd_motion lost its '
                    'liveliness and was not back by the end of the window', now)
            return actions + [_ZERO] + self._finish(
                ABORTED, DURATION, f'the window ({w.cmd.duration:g} s) ended first', now)
        if not self.odom_fresh(now):
            actions.append(Note(PROBLEM, 'odom_stale',
                                f'no odometry for {now - self._odom.at:.2f} s (odom_timeout '
                                f'{self.config.odom_timeout:g} s): window aborted'))
            return actions + [_ZERO] + self._finish(ABORTED, ODOM_STALE,
                                                    'odometry went stale', now)
        if w.paused:
            w.progress.clear()
            return actions + [_ZERO]
        if self.base_problem is not None and c.check_progress:
            # Nothing takes the commands: send none that moves, and end after a while.
            w.linear = w.angular = 0.0
            w.progress.clear()
            if w.base_wait is None:
                w.base_wait = now
            if now - w.base_wait >= c.follow_timeout:
                return actions + self._fail(NO_BASE, 'no_base_windows',
                                            f'{self.base_problem}: window aborted', now)
            return actions + [_ZERO]
        w.base_wait = None
        lagging = self._not_following(w, now)
        if lagging is not None:
            return actions + self._fail(NOT_FOLLOWING, 'not_following', lagging, now)
        velocity = self._control(w, now)
        if velocity is None:
            self._fault = None
            return actions + [_ZERO] + self._finish(DONE, NONE, 'done', now)
        w.linear, w.angular = velocity.linear, velocity.angular
        return actions + [velocity]

    def shutdown(self, now: float) -> list[Action]:
        """The node is going down: stand still, end the window, refuse what comes."""
        self._shut = True
        return [_ZERO] + self._finish(ABORTED, SHUTDOWN, 'the executor shut down', now)

    # --- the closed loop -------------------------------------------------------------------

    def _not_following(self, w: Window, now: float) -> str | None:
        """Why the base does not follow the commands of this phase, or None: over the last
        ``follow_timeout`` it made less than FOLLOW_RATIO of the turn or drive the commands
        asked for (nothing: stuck; the other way: inverted)."""
        c = self.config
        pose = self._odom.pose
        if not c.check_progress or w.phase == SETTLE or pose is None:
            w.progress.clear()
            return None
        turn = w.phase == TURN
        # The last command, held since the last tick.
        speed = w.angular if turn else w.linear
        w.asked += speed * self._interval
        made = w.turned if turn else w.driven(pose)
        track = w.progress
        if track and track[-1][1] != w.phase:
            track.clear()
        track.append((now, w.phase, w.asked, made, speed))
        horizon = now - c.follow_timeout
        while len(track) > 1 and track[1][0] <= horizon:
            track.popleft()
        since, _, asked0, made0, _ = track[0]
        asked, made = w.asked - asked0, made - made0
        if since > horizon or abs(asked) < MIN_ASKED[0 if not turn else 1]:
            return None
        sign = math.copysign(1.0, asked)
        # Only commands all one way are judged: a lagging base that the loop corrects back
        # and forth makes the opposite of the last commands for a while, and is no fault.
        if made * sign >= FOLLOW_RATIO * abs(asked) or any(s * sign < 0.0 for *_, s in track):
            return None
        unit = 'rad' if turn else 'm'
        return (f'the base does not follow: in {now - since:.2f} s the commands asked for '
                f'{asked:+.3f} {unit} of {"turn" if turn else "drive"}, odometry shows '
                f'{made:+.3f} {unit} (stuck, inverted, or another type on cmd_vel?): '
                'window aborted')

    def _control(self, w: Window, now: float) -> Velocity | None:
        """The velocity for this tick, None when the window is done."""
        c = self.config
        dt = self._interval
        o = self._odom
        pose = o.pose
        assert pose is not None
        if w.phase == SETTLE:
            # Done once odometry, measured since the zeros went out, shows the robot still
            # on its mark; a base that lagged and stopped short goes on (never backwards).
            still = (o.at >= w.settle_since and abs(o.linear) <= c.linear_accel * c.dt
                     and abs(o.angular) <= c.angular_accel * c.dt)
            if not still:
                return _ZERO
            w.finishing = False
            w.linear = w.angular = 0.0
            if w.drive_start is not None:
                if w.cmd.distance - w.driven(pose) <= c.distance_tolerance:
                    return None
                w.phase = DRIVE
            else:
                if abs(w.cmd.heading - w.turned) <= c.heading_tolerance:
                    return None
                w.phase = TURN
        # Where the base is by now, if its pose was measured a while ago (see odom()); and
        # the time to cover the last bit in: one tick for a base that answers at once, a few
        # delays for one that lags (commands lag as odometry does).
        ahead = min(o.age + max(0.0, now - o.at) + c.response_delay, c.odom_timeout)
        settle = dt + 3.0 * max(self.lag, c.response_delay)
        if w.phase == TURN:
            left = w.cmd.heading - w.turned - o.angular * ahead
            if not self._settled(w, left, c.heading_tolerance):
                angular = profile(left, w.angular, c.max_angular_speed, c.angular_accel, dt,
                                  settle)
                w.finishing = abs(angular) == abs(left) / settle
                return Velocity(0.0, angular)
            w.finishing = False
            w.angular = 0.0
            if w.cmd.distance <= 0.0:
                return self._settle(w, now)
            w.phase = DRIVE
            w.drive_start = pose
        left = w.cmd.distance - w.driven(pose) - max(0.0, o.linear) * ahead
        # Never back up: past the mark (a base that lagged its commands) the drive is over.
        linear = max(0.0, profile(left, w.linear, c.max_linear_speed, c.linear_accel, dt,
                                  settle))
        if (self._settled(w, left, c.distance_tolerance) or left < -c.distance_tolerance
                or (left <= c.distance_tolerance and linear == 0.0)):
            return self._settle(w, now)
        w.finishing = linear == left / settle
        # Hold the direction: a rate proportional to the heading error, ramped and capped.
        error = wrap_angle(w.direction - pose.yaw)
        want = max(-c.max_angular_speed, min(c.max_angular_speed, c.heading_gain * error))
        step = c.angular_accel * dt
        angular = max(w.angular - step, min(w.angular + step, want))
        return Velocity(linear, angular)

    @staticmethod
    def _settle(w: Window, now: float) -> Velocity:
        w.phase = SETTLE
        w.settle_since = now
        w.linear = w.angular = 0.0
        return _ZERO

    # --- helpers ---------------------------------------------------------------------------

    @staticmethod
    def _settled(w: Window, left: float, tolerance: float) -> bool:
        # Within tolerance, and either on the mark or after the command that covers the rest:
        # an ideal base then stops exactly on it, a lagging one within tolerance.
        return abs(left) <= tolerance and (w.finishing or abs(left) < 1e-12)

    def _pause(self, w: Window) -> None:
        w.paused = True
        w.linear = w.angular = 0.0

    def _count(self, result: Result) -> Result:
        self.results[result.status] = self.results.get(result.status, 0) + 1
        self.last_result = result
        return result

    def _finish(self, status: str, reason: str, message: str, now: float) -> list[Action]:
        """End the window in progress (if any) with its result; zeros for a few ticks."""
        self._zero_ticks = self.config.idle_zero_ticks
        w = self.window
        if w is None:
            return []
        self.window = None
        pose = self._odom.pose
        driven = w.driven(pose) if pose is not None else 0.0
        cmd = w.cmd
        return [self._count(Result(status, reason, message, cmd.heading, cmd.distance,
                                   cmd.duration, cmd.stamp, cmd.scan_id, w.turned, driven,
                                   now - w.start))]

    def _drive(self, writer: bytes, now: float) -> list[Action]:
        self._drivers[writer] = now
        actions = list(self._expire(now))
        if len(self._drivers) > 1 and not self._conflict:
            self._conflict = True
            actions.append(Note(ALERT, 'conflicts',
                                f'{len(self._drivers)} writers command drives on cmd_motion '
                                f'within {self.config.conflict_window:g} s: two commanders '
                                '(a second planner?) fight over the robot'))
        return actions

    def _expire(self, now: float) -> list[Note]:
        horizon = now - self.config.conflict_window
        for writer in [w for w, t in self._drivers.items() if t < horizon]:
            del self._drivers[writer]
        if self._conflict and len(self._drivers) <= 1:
            self._conflict = False
            return [Note(INFO, 'conflicts_cleared', 'one commander of cmd_motion again')]
        return []
