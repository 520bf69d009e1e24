"""What the simulated base decides (ROS-free): which commands it executes, when it stops.

:class:`BaseCore` takes events (a command with its stamp and its writer, a change in the
liveliness of the command writers, a clock tick) and drives a :class:`SimRobot`; each event
returns the notes the node turns into counters, log lines and /diagnostics:

- a MOVE is executed only if it is stamped neither longer ago than ``max_command_age`` nor
  further ahead than ``max_future`` (a command from the future is as untrustworthy as a stale
  one: executed, it would also pass any later age check), its duration is positive, finite
  and at most ``max_window`` (no single command drives for long without a fresh one: a hung
  commander that is still "alive" moves the robot for one bounded window at most), and its
  heading and distance are finite and in range. Anything else is refused and counted;
  a refused command never cancels the window in progress. STOP is always obeyed.
- a window runs from its stamp (or from ``now`` when stamped a little ahead), not from when
  it arrived: the window its commander planned, which ends when the commander expects it to
  end however late it was delivered (the planner waits for that end before it scans again).
- when the last live writer of the command topic is lost, the robot stands still at once and
  the base reports WARN until a writer is alive again. The window is paused, not dropped: a
  writer alive again before its end lets it go on (it still ends at its end). A lapse of a
  wall-clock lease under CPU starvation (a simulation at 20x real time loses 20 simulated
  seconds per second of lapse) then costs a pause, not the rest of the window; a commander
  that is really gone never comes back, and its window simply expires.
- two commanders: a writer that commands a drive (a MOVE with distance > 0) is a commander.
  Headings-only MOVEs (the reader turning the robot in ``pointing: base``) and STOPs do not
  make a writer a commander, so the reader that shares the topic with the planner is no
  conflict. While more than one commander has driven within the last ``conflict_window``
  seconds, the base reports ERROR (and says so once, as an error line). A writer lost
  (liveliness) forgets every commander, so a planner restarted under a new identity is no
  conflict with the one it replaced; real conflicts show again at their next drives.

Which writer sent a command: rclpy (Jazzy) gives a subscription callback the message info
without the publisher's GID, but with the publication sequence number, which each writer
counts up by one per message. :class:`WriterTracks` tells writers apart by it: a message
continues the track whose last number is just below its own, else starts a new track.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from wmr_sim.robot import SimRobot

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


@dataclass(frozen=True)
class BaseConfig:
    """Acceptance limits of the base (s; stamps and ``now`` on one clock)."""

    max_window: float = 15.0
    max_command_age: float = 1.0
    max_future: float = 0.5
    conflict_window: float = 30.0

    def __post_init__(self) -> None:
        checks = (('max_window', 0.0, False), ('max_command_age', 0.0, True),
                  ('max_future', 0.0, True), ('conflict_window', 0.0, False))
        for name, low, inclusive in checks:
            value = getattr(self, name)
            ok = math.isfinite(value) and (value >= low if inclusive else value > low)
            if not ok:
                relation = '>=' if inclusive else '>'
                raise ValueError(f'{name} must be finite and {relation} {low:g}, got {value}')


@dataclass(frozen=True)
class Command:
    """One command as the base reads it (ROS-free)."""

    kind: str                 # STOP, MOVE or anything else (refused)
    stamp: float              # s, on the base's clock
    heading: float = 0.0
    distance: float = 0.0
    duration: float = 0.0
    writer: bytes = b''       # the publisher's identity (GID); empty: unknown


@dataclass(frozen=True)
class Note:
    """Something the node must count, log or report."""

    kind: str      # COUNT, PROBLEM, INFO or ALERT
    counter: str
    message: str = ''


class WriterTracks:
    """Writer identities from publication sequence numbers (see the module doc).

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


class BaseCore:
    """The base's decisions; the robot it drives is ``robot``."""

    def __init__(self, robot: SimRobot, config: BaseConfig | None = None) -> None:
        self.robot = robot
        self.config = config or BaseConfig()
        self.commander_lost = False
        self.writers_alive = 0
        self.rejected = 0
        # Commanders (writers of drives) and the time of their last drive.
        self._drivers: dict[bytes, float] = {}
        self._conflict = False
        self.tracks = WriterTracks(self.config.conflict_window)

    def writer_of(self, sequence: int | None, kind: str, distance: float, now: float) -> bytes:
        """The identity of the writer of a command numbered ``sequence`` by its writer."""
        self.tracks.expiry = self.config.conflict_window
        drive = kind == MOVE and isinstance(distance, float) and distance > 0.0
        return self.tracks.identify(sequence, now, drive)

    # --- events ----------------------------------------------------------------------------

    def command(self, cmd: Command, now: float) -> list[Note]:
        """A command arrived at ``now``: execute it or refuse it."""
        if cmd.kind == STOP:
            self.robot.stop()
            return [Note(COUNT, 'stop_commands')]
        reason = self.refusal(cmd, now)
        if reason is None:
            try:
                self.robot.command(cmd.heading, cmd.distance, cmd.duration,
                                   min(cmd.stamp, now))
            except ValueError as err:
                reason = f'command refused: {err}'
        if reason is not None:
            # An unsafe command is never executed, and does not cancel a safe stop.
            self.rejected += 1
            return [Note(PROBLEM, 'rejected_commands', reason)]
        notes = [Note(COUNT, 'move_commands')]
        if cmd.distance > 0.0:
            notes += self._drive(cmd.writer, now)
        return notes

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
        return None

    def liveliness(self, alive_count: int, alive_change: int) -> list[Note]:
        """The number of live command writers changed: stop when the last one is lost."""
        self.writers_alive = alive_count
        notes: list[Note] = []
        if alive_change < 0:
            # Which writer went is not known: forget every commander (see the module doc).
            self._drivers.clear()
            self.tracks.clear()
            if self._conflict:
                self._conflict = False
                notes.append(Note(INFO, 'conflicts_cleared',
                                  'a writer of cmd_motion is gone: commanders forgotten'))
        if alive_count == 0 and alive_change < 0:
            self.robot.pause()
            self.commander_lost = True
            notes.append(Note(PROBLEM, 'commanders_lost',
                              'last live writer of cmd_motion lost: robot stopped'))
        elif alive_count > 0 and self.commander_lost:
            self.commander_lost = False
            resumed = self.robot.window is not None
            self.robot.pause(False)
            notes.append(Note(INFO, 'commanders_back', 'a live writer of cmd_motion is back'
                              + (': the window goes on until its end' if resumed else '')))
        return notes

    def tick(self, now: float, dt: float) -> list[Note]:
        """Advance the robot to ``now``; commanders that fell silent are forgotten."""
        self.robot.step(now, dt)
        return self._expire(now)

    # --- state -----------------------------------------------------------------------------

    @property
    def commanders(self) -> int:
        """Writers that commanded a drive within the last ``conflict_window``."""
        return len(self._drivers)

    @property
    def conflict(self) -> bool:
        """True while more than one commander drives the robot."""
        return self._conflict

    def status(self) -> tuple[str, str]:
        """(level, message) of the base now."""
        if self._conflict:
            return ERROR, (f'{self.commanders} writers command drives on cmd_motion '
                           '(two planners?)')
        if self.commander_lost:
            return WARN, 'stopped: no live writer of cmd_motion'
        return OK, 'moving' if self.robot.moving else 'standing still'

    # --- commanders ------------------------------------------------------------------------

    def _drive(self, writer: bytes, now: float) -> list[Note]:
        self._drivers[writer] = now
        notes = self._expire(now)
        if len(self._drivers) > 1 and not self._conflict:
            self._conflict = True
            notes.append(Note(ALERT, 'conflicts',
                              f'{len(self._drivers)} writers command drives on cmd_motion '
                              f'within {self.config.conflict_window:g} s: two commanders '
                              '(a second planner?) fight over the robot'))
        return notes

    def _expire(self, now: float) -> list[Note]:
        horizon = now - self.config.conflict_window
        for writer in [w for w, t in self._drivers.items() if t < horizon]:
            del self._drivers[writer]
        if self._conflict and len(self._drivers) <= 1:
            self._conflict = False
            return [Note(INFO, 'conflicts_cleared', 'one commander of cmd_motion again')]
        return []
