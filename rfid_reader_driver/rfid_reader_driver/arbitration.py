"""Sharing the base with the planner, ROS-free: which ``cmd_motion`` commands are the reader's
own, which are another node's, and until when another node's MOVE window runs.

With ``pointing: base`` the reader and the planner both command the base. The reader turns
the robot only while the planner waits for a scan, so it must see every command the planner
sends and tell it apart from its own, which it receives too. A header stamp does not tell
them apart (two nodes stamp from the same 20 Hz simulated clock, so a planner STOP can carry
the stamp of the reader's last turn), and rclpy does not give the publisher of a message.
The reader therefore marks each of its turns with a nonce in ``reason``: a random token of
this arbiter plus a sequence number. A command is the reader's own only when it is a MOVE
carrying a nonce this arbiter issued and not yet seen back, with the same heading, duration
and scan id. Everything else is another node's.

Another node's MOVE is refused (counted, no effect) when its duration is not a positive
finite number of at most :data:`MAX_WINDOW`, or when it is stamped further ahead of the
reader's clock than :data:`STAMP_LEAD` (the base refuses such commands as well): a window
that ends in a far future would otherwise stop the scans for good. Its window runs until
its stamp plus its duration, or until the motion executor reports it (:meth:`window_over`):
the planner plans from a scan that starts once the motion is over, not after the full
window.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import secrets

from rfid_core.names import READER_TURN_REASON

# How far ahead of the reader's clock a stamp may be (s): the clock messages of a simulation
# reach the nodes a tick or two apart, wall clocks of two hosts a little more.
STAMP_LEAD = 1.0
# The longest window a base accepts (the largest value of wmr_sim's max_window, s).
MAX_WINDOW = 3600.0
# Two stamps closer than this (s) are one: a stamp goes through the messages as integer ns.
_STAMP_MATCH = 1e-6
# Own turns still awaited back from the middleware.
_KEPT = 8

MOVE = 'move'
STOP = 'stop'
# How the reason of every turn of the reader begins (tools that show the planner's windows
# leave these out).
TURN_REASON = READER_TURN_REASON


@dataclass(frozen=True)
class Command:
    """A ``cmd_motion`` command as the core sees it. ``mode`` is MOVE, STOP or the raw value
    of an unknown mode; ``stamp`` in seconds of the reader's clock."""

    mode: str | int
    stamp: float
    heading: float = 0.0
    distance: float = 0.0
    duration: float = 0.0
    scan_id: int = 0
    reason: str = ''


@dataclass(frozen=True)
class Verdict:
    """What a received command means: ``own``, ``refused`` (counter, why) or a foreign
    ``kind`` (MOVE / STOP) that takes the base."""

    own: bool = False
    kind: str = ''
    counter: str = ''
    problem: str = ''


class CommandArbiter:
    """Marks the reader's own turns and judges every command received on ``cmd_motion``."""

    def __init__(self, token: str | None = None) -> None:
        self.token = token or secrets.token_hex(6)
        self._seq = 0
        self._own: list[tuple[str, float, float, int]] = []
        self.foreign_until = -math.inf
        # The newest foreign MOVE: (stamp, scan_id, heading, distance, duration), and the
        # holds of the reader's own (after a scan, after a turn back).
        self._foreign: tuple[float, int, float, float, float] | None = None
        self._held = -math.inf

    def mark(self, heading: float, duration: float, scan_id: int) -> str:
        """The ``reason`` of an own turn about to be published (remembered to be recognised)."""
        self._seq += 1
        reason = f'{TURN_REASON} {self.token}-{self._seq}'
        self._own = self._own[-(_KEPT - 1):] + [(reason, heading, duration, scan_id)]
        return reason

    def _take_own(self, cmd: Command) -> bool:
        key = (cmd.reason, cmd.heading, cmd.duration, cmd.scan_id)
        if cmd.mode == MOVE and key in self._own:
            self._own.remove(key)
            return True
        return False

    def judge(self, cmd: Command, now: float) -> Verdict:
        """Judge ``cmd`` received at ``now`` (s); a foreign MOVE extends :attr:`foreign_until`."""
        if self._take_own(cmd):
            return Verdict(own=True)
        if cmd.mode == STOP:
            # A base stops on any STOP, whatever its stamp: so does the scan.
            return Verdict(kind=STOP)
        if cmd.mode != MOVE:
            return Verdict(counter='bad_commands', problem=f'cmd_motion with mode {cmd.mode!r}')
        duration = cmd.duration
        if not isinstance(duration, float) or not math.isfinite(duration) \
                or not 0.0 < duration <= MAX_WINDOW:
            return Verdict(counter='bad_commands', problem='cmd_motion MOVE with a bad duration')
        stamp = cmd.stamp
        if not math.isfinite(stamp):
            return Verdict(counter='bad_commands', problem='cmd_motion MOVE with a bad stamp')
        lead = stamp - now
        if lead > STAMP_LEAD:
            return Verdict(counter='future_commands',
                           problem=f'cmd_motion MOVE stamped {lead:.3g} s ahead ignored')
        self.foreign_until = max(self.foreign_until, stamp + duration)
        self._foreign = (stamp, cmd.scan_id, cmd.heading, cmd.distance, duration)
        return Verdict(kind=MOVE)

    def window_over(self, stamp: float, scan_id: int, heading: float, distance: float,
                    duration: float, now: float) -> bool:
        """The executor reported the window of the command (``stamp``, ``scan_id``,
        ``heading``, ``distance``, ``duration``) over at ``now``: when that is the newest
        foreign MOVE (the one the base ran last), its window ends now; True then."""
        f = self._foreign
        if f is None or not all(isinstance(v, (int, float)) and math.isfinite(v)
                                for v in (stamp, heading, distance, duration, now)):
            return False
        if (abs(stamp - f[0]) > _STAMP_MATCH or scan_id != f[1] or heading != f[2]
                or distance != f[3] or duration != f[4]):
            return False
        self._foreign = None
        self.foreign_until = max(self._held, min(self.foreign_until, now))
        return True

    def hold(self, until: float) -> None:
        """Start no turn before ``until`` (s) either (after a scan, after a turn back)."""
        self.foreign_until = max(self.foreign_until, until)
        self._held = max(self._held, until)

    def clock_reset(self, now: float) -> None:
        """The clock went back (a simulation restarted): forget windows of the old clock."""
        if self.foreign_until > now + MAX_WINDOW + STAMP_LEAD:
            self.foreign_until = -math.inf
            self._held = -math.inf
            self._foreign = None
