"""One approach's record from what its topics say, live or from its bag (ROS-free).

:class:`RunMonitor` takes the samples of an approach as they come (true poses, estimates,
``cmd_motion`` commands, the executor's reports) and keeps its :class:`RunRecord`: a window per
MOVE of the planner, with the true pose when it was commanded and the estimate it was planned
from; the true path from the first command to the STOP that ended the approach; the outcome.
``approach_monitor`` feeds it live and prints the windows it completes;
``rfid_eval.plot_tool.record_from_bag`` feeds it a bag's samples in time order, so the live
record and the bag's are one logic.

Topics are delivered independently, so a window is completed once both its command and the
estimate of its scan are in, and a report of the executor may come before its command. The
reader's own turns (``pointing: base``, marked in their reason) are no windows of the
approach and are left out, their reports with them.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from rfid_core.kinematics import Pose2D, target_in_base
from rfid_core.names import READER_TURN_REASON
from rfid_core.run_data import CommandSample, EstimateSample, final_outcome, MOVE, PoseSample, STOP
from rfid_core.run_record import RunRecord, WindowRecord

# Estimates, reports and the reader's turns kept for windows not yet complete.
MEMORY = 100


@dataclass(frozen=True)
class ResultSample:
    """A MotionResult: the executor's report of the MOVE stamped ``command_stamp_ns``, its
    ``status`` and ``reason`` in words ('done', 'none', ...) and what it executed."""

    scan_id: int
    command_stamp_ns: int
    status: str
    reason: str
    executed_turn: float
    executed_distance: float


def is_reader_turn(command: CommandSample) -> bool:
    """True for a MOVE the reader sent to point the antenna (``pointing: base``): a scan,
    not a window of the plan."""
    return command.mode == MOVE and command.reason.startswith(READER_TURN_REASON)


def stamp_ns(t: float) -> int:
    """A stamp in seconds as the integer nanoseconds a message carries."""
    return int(round(t * 1e9))


def _remember(store: dict, key: object, value: object) -> None:
    store[key] = value
    while len(store) > MEMORY:
        store.pop(next(iter(store)))


class RunMonitor:
    """Keeps the record of one approach to the tag at ``target`` judged by ``eps``."""

    def __init__(self, target: tuple[float, float], eps: float) -> None:
        self.record = RunRecord((float(target[0]), float(target[1])), float(eps))
        self.done = False
        self.pose_now: Pose2D | None = None
        self.first_pose_time: float | None = None
        self._t0: float | None = None  # first command: the approach's clock starts
        self._estimates: dict[int, EstimateSample] = {}
        self._pending: list[WindowRecord] = []
        self._results: dict[int, ResultSample] = {}  # reports of windows not yet recorded
        self._turns: dict[tuple[int, int], None] = {}  # the reader's turns: (scan, stamp ns)
        self.reader_turns = 0

    @property
    def started(self) -> bool:
        """True once the planner's first command is in."""
        return self._t0 is not None

    def pose(self, p: PoseSample) -> None:
        """A true pose of the base."""
        self.pose_now = Pose2D(p.x, p.y, p.yaw)
        if self.first_pose_time is None:
            self.first_pose_time = p.t
        if self._t0 is not None and not self.done:
            self.record.note_pose(p.t, self.pose_now)

    def estimate(self, e: EstimateSample) -> list[WindowRecord]:
        """An estimate; returns the windows it completes."""
        _remember(self._estimates, e.scan_id, e)
        return self._flush()

    def result(self, r: ResultSample) -> None:
        """The executor's report of a window."""
        if self.done or (r.scan_id, r.command_stamp_ns) in self._turns:
            return
        # The latest window of that scan (a command and its report may cross on the wire).
        for w in reversed(self.record.windows):
            if w.scan_id == r.scan_id:
                if not w.motion_status:
                    _note_result(w, r)
                return
        _remember(self._results, r.scan_id, r)

    def command(self, c: CommandSample, c_stamp_ns: int | None = None) -> list[WindowRecord]:
        """A command on ``cmd_motion`` (``c_stamp_ns``: its stamp exactly, default from
        ``c.t``); returns the windows it completes."""
        ns = stamp_ns(c.t) if c_stamp_ns is None else c_stamp_ns
        if is_reader_turn(c):
            self.reader_turns += 1
            _remember(self._turns, (c.scan_id, ns), None)
            early = self._results.get(c.scan_id)
            if early is not None and early.command_stamp_ns == ns:
                del self._results[c.scan_id]
            return []
        if self.done or self.pose_now is None:
            return []
        pose = self.pose_now
        if c.mode == STOP:
            outcome = final_outcome(c.mode, c.outcome)
            if outcome is not None:
                self.record.final_pose = (pose.x, pose.y, pose.yaw)
                self.end_at(c.t)
                return self.finish(outcome, c.reason)
            return []
        if c.mode != MOVE:
            return []
        r, b = target_in_base(pose, *self.record.target)
        if self._t0 is None:
            self._t0 = c.t
            self.record.start_time = c.t
            self.record.note_pose(c.t, pose)
        w = WindowRecord(len(self.record.windows) + 1, c.t - self._t0, c.scan_id,
                         math.nan, math.nan, math.nan, math.nan,
                         c.heading, c.distance, c.next_heading, c.next_distance, r, b,
                         (pose.x, pose.y, pose.yaw))
        early = self._results.pop(c.scan_id, None)
        if early is not None:
            _note_result(w, early)
        self.record.windows.append(w)
        self._pending.append(w)
        return self._flush()

    def finish(self, outcome: str, reason: str) -> list[WindowRecord]:
        """End the approach with ``outcome`` ('arrived', 'stopped', 'timeout', ...); returns
        the windows whose estimate never came."""
        self._flush()
        unfinished, self._pending = self._pending, []
        self.record.outcome = outcome
        self.record.reason = '' if outcome == 'arrived' else reason
        self.done = True
        return unfinished

    def _flush(self) -> list[WindowRecord]:
        done = []
        while self._pending and self._pending[0].scan_id in self._estimates:
            w = self._pending.pop(0)
            est = self._estimates[w.scan_id]
            if w.window == 1:
                self.record.first_scan_start = est.scan_start
            if est.found:
                w.est_range, w.est_bearing = est.range, est.bearing
                w.est_range_stddev, w.est_bearing_stddev = est.range_stddev, est.bearing_stddev
            done.append(w)
        return done

    def end_at(self, t: float) -> None:
        """The approach ends at the stamp of its STOP: poses stamped later (delivered before
        the STOP) are not part of it."""
        rec = self.record
        if self._t0 is None or not math.isfinite(t) or t < self._t0:
            return
        while len(rec.path) > 1 and rec.path[-1][0] > t:
            rec.path.pop()
        ranges = [math.hypot(rec.target[0] - x, rec.target[1] - y) for _, x, y in rec.path]
        rec.final_true_range, rec.closest_approach = ranges[-1], min(ranges)
        rec.elapsed = t - self._t0


def _note_result(w: WindowRecord, r: ResultSample) -> None:
    w.motion_status = r.status
    w.motion_reason = r.reason
    w.executed_turn = float(r.executed_turn)
    w.executed_distance = float(r.executed_distance)
