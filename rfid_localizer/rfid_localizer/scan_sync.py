"""Scans with the robot's pose (ROS-free): reads and odometry in, scans ready to estimate out.

Reads and odometry arrive on separate topics, each in its own order. A scan is estimated
with the pose the robot had when it ended, so a complete scan waits, boundedly, for odometry
to reach its end stamp. The rules, in one place for the localizer and the calibration:

* reads go through a :class:`~rfid_localizer.assembler.ScanAssembler`; a read stamped before
  the epoch, or further in the future than ``future_tolerance``, is refused first (a scan
  ending in the future would wait for odometry that never comes, and no estimate can carry
  a stamp before 1970);
* odometry stamped before the epoch or in the future is refused (one future pose would make
  every later one look out of order and freeze the history);
* a complete scan waits at most ``odom_wait`` (from its end, or from when it completed if it
  ended later than that) for odometry up to its end; without it, the scan is released with
  no pose, or dropped when ``require_pose``;
* a scan the robot moved through is dropped: reads from two poses describe no single place;
  with ``turning_scans`` (the reader's base pointing turns the robot in place to each scan
  angle and back) a scan is dropped when the robot's position moved, or when it ended off
  the heading of the scan's frame (the first read's heading less that read's angle) by more
  than the reader's two tolerances (``turn_tolerance`` each: at the first angle, back home);
* a scan with the code and the pose of the last one released is marked ``repeated``: the
  same code from the same pose says nothing new, and fusing it again would only make the
  belief overconfident (and depend on how long the robot waits).

Every call returns what it released and the problems it met (a counter name and a message);
:attr:`ScanSync.counters` keeps the totals.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field
import math

import numpy as np

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import ScanPlan
from rfid_localizer.assembler import Read, Scan, ScanAssembler
from rfid_localizer.odom_history import OdomHistory

STILL_TOLERANCE = 1e-3  # m and rad: the robot counts as standing still through a scan
# m: how far a base turning in place may seem to move its centre in odometry (wheel slip,
# encoder steps) during a base-pointed scan
TURN_SLIP = 0.01
MAX_WAITING = 1000  # complete scans held for odometry at most (a flood must not grow memory)


@dataclass(frozen=True)
class Problem:
    """An input refused or a scan given up: the counter it counts in, and why."""

    counter: str
    message: str


@dataclass(frozen=True)
class ReadyScan:
    """A complete scan to estimate, with the robot's odom pose at its end (None: unknown)."""

    scan: Scan
    pose: Pose2D | None
    repeated: bool = False  # same code, same pose as the last scan released with a pose


@dataclass
class SyncOutput:
    """What one event released and what it refused."""

    scans: list[ReadyScan] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)


@dataclass(frozen=True)
class SyncConfig:
    """How long to wait and what to require; times in s (``odom_wait`` may be inf: offline)."""

    scan_timeout: float = 5.0
    odom_wait: float = 5.0
    require_pose: bool = False  # drop a scan with no pose (fusion; calibration)
    require_start_pose: bool = False  # drop a scan not seen still from its start (calibration)
    future_tolerance: float | None = None  # default: scan_timeout
    turning_scans: bool = False  # the reader turns the robot during a scan (pointing base)
    turn_tolerance: float = 0.02  # rad: within this of each scan angle (the reader's)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.turn_tolerance) and self.turn_tolerance > 0.0):
            raise ValueError(f'turn_tolerance must be finite and > 0, got '
                             f'{self.turn_tolerance}')
        if not (math.isfinite(self.scan_timeout) and self.scan_timeout > 0.0):
            raise ValueError(f'scan_timeout must be finite and > 0, got {self.scan_timeout}')
        if math.isnan(self.odom_wait) or self.odom_wait < 0.0:
            raise ValueError(f'odom_wait must be >= 0, got {self.odom_wait}')
        tol = self.future_tolerance
        if tol is not None and (math.isnan(tol) or tol < 0.0):
            raise ValueError(f'future_tolerance must be >= 0, got {tol}')

    @property
    def future(self) -> float:
        """How far ahead of the clock a stamp may be (s)."""
        return self.scan_timeout if self.future_tolerance is None else self.future_tolerance


def moved(a: Pose2D, b: Pose2D, tol: float = STILL_TOLERANCE) -> bool:
    """Whether the robot moved (more than ``tol`` m or rad) between two poses."""
    return (math.hypot(a.x - b.x, a.y - b.y) > tol
            or abs(math.remainder(a.yaw - b.yaw, math.tau)) > tol)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class ScanSync:
    """Assembles reads into scans and pairs each with the pose at its end (module docs)."""

    def __init__(self, plan: ScanPlan, config: SyncConfig | None = None) -> None:
        self.counters: Counter[str] = Counter()
        self._odom = OdomHistory()
        self._waiting: deque[tuple[Scan, float]] = deque()
        self.reconfigure(plan, config if config is not None else SyncConfig())

    def reconfigure(self, plan: ScanPlan, config: SyncConfig) -> None:
        """New rules: the open scan is dropped (as when the node restarts its assembler), the
        last released scan is forgotten; odometry is kept, and so are the complete scans
        waiting for it when the scan plan is the same."""
        if not isinstance(config, SyncConfig):
            raise ValueError('config must be a SyncConfig')
        if getattr(self, 'plan', None) != plan:
            self._waiting.clear()
        self.plan = plan
        self.config = config
        self.assembler = ScanAssembler(plan, config.scan_timeout)
        self._last: tuple[Pose2D, np.ndarray] | None = None

    @property
    def waiting(self) -> int:
        """Complete scans waiting for odometry."""
        return len(self._waiting)

    def _problem(self, out: SyncOutput, counter: str, message: str) -> None:
        self.counters[counter] += 1
        out.problems.append(Problem(counter, message))

    def _future(self, stamp: float, now: float) -> bool:
        # A clock at zero (simulated time not started yet) says nothing about the future.
        return now > 0.0 and stamp - now > self.config.future

    def add_read(self, read: Read, now: float) -> SyncOutput:
        """One read at clock time ``now``."""
        out = SyncOutput()
        if math.isfinite(read.stamp) and read.stamp < 0.0:
            self._problem(out, 'dropped.before_epoch',
                          f'read stamped {read.stamp:.6g} s, before 1970')
            return out
        if math.isfinite(read.stamp) and self._future(read.stamp, now):
            self._problem(out, 'dropped.future_stamp',
                          f'read stamped {read.stamp - now:.3g} s in the future')
            return out
        a = self.assembler
        before = sum(a.dropped.values()), sum(a.incomplete.values())
        reasons, ignored = Counter(a.dropped), Counter(a.rssi_ignored)
        scan = a.add(read)
        if sum(a.dropped.values()) > before[0]:
            reason, = (a.dropped - reasons).keys()
            self._problem(out, 'dropped_reads', f'dropped a read ({reason})')
        for reason in a.rssi_ignored - ignored:
            self._problem(out, f'rssi_ignored.{reason}', f'RSSI {read.rssi} of read '
                          f'{read.index} of scan {read.scan_id} ignored ({reason})')
        if sum(a.incomplete.values()) > before[1]:
            self._problem(out, 'incomplete_scans', 'a scan did not complete')
        if scan is not None:
            if len(self._waiting) >= MAX_WAITING:
                old, _ = self._waiting.popleft()
                self._problem(out, 'odom_lag', f'scan {old.scan_id} dropped: '
                              f'{MAX_WAITING} scans wait for odometry')
            self._waiting.append((scan, now))
        self._drain(now, out)
        return out

    def add_odom(self, stamp: float, pose: Pose2D, now: float) -> SyncOutput:
        """The robot's odom pose at ``stamp``, received at clock time ``now``."""
        out = SyncOutput()
        if not (_finite(stamp) and isinstance(pose, Pose2D)
                and _finite(pose.x, pose.y, pose.yaw)):
            self._problem(out, 'bad_odom', 'non-finite odometry ignored')
        elif stamp < 0.0:
            self._problem(out, 'bad_odom', f'odometry stamped {stamp:.6g} s, before 1970')
        elif self._future(stamp, now):
            self._problem(out, 'bad_odom', f'odometry stamped {stamp - now:.3g} s in the future')
        else:
            latest = self._odom.latest_stamp
            if latest is not None and stamp < latest:
                self._problem(out, 'odom_out_of_order',
                              f'odometry stamped {latest - stamp:.3g} s before the newest')
            else:
                self._odom.add(stamp, pose)
        self._drain(now, out)
        return out

    def tick(self, now: float) -> SyncOutput:
        """The clock: times out a silent scan, gives up waits that lasted too long."""
        out = SyncOutput()
        if self.assembler.expire(now):
            self._problem(out, 'incomplete_scans', 'a scan timed out')
        self._drain(now, out)
        return out

    def finish(self) -> SyncOutput:
        """No more input (the end of a recording): every waiting scan is decided now."""
        out = SyncOutput()
        self._drain(math.inf, out, force=True)
        return out

    def _moved(self, start: Pose2D, end: Pose2D) -> bool:
        """Whether the robot moved from the scan's first read (``start``) to its end."""
        c = self.config
        if not c.turning_scans:
            return moved(start, end)
        # The first read was made turned to its angle; the scan ends back at the frame's.
        first_angle = self.plan.angles[self.plan.read_order()[0][1]]
        origin = start.yaw - first_angle
        return (math.hypot(start.x - end.x, start.y - end.y) > TURN_SLIP
                or abs(math.remainder(end.yaw - origin, math.tau)) > 2.0 * c.turn_tolerance)

    def _drain(self, now: float, out: SyncOutput, force: bool = False) -> None:
        while self._waiting:
            scan, completed = self._waiting[0]
            pose = self._odom.pose_at(scan.end)
            deadline = min(scan.end, completed) + self.config.odom_wait
            if pose is None and not force and not now > deadline:
                return
            self._waiting.popleft()
            start = self._odom.pose_at(scan.start)
            if pose is not None and start is not None and self._moved(start, pose):
                self._problem(out, 'moving_scans',
                              f'scan {scan.scan_id} dropped: the robot moved during it')
                continue
            if pose is None and self.config.require_pose:
                # Estimating with a pose from before the scan would put it in the wrong place.
                latest = self._odom.latest_stamp
                self._problem(out, 'odom_lag', f'scan {scan.scan_id} dropped: no odometry up '
                              f'to its end (newest {"none" if latest is None else latest})')
                continue
            if start is None and self.config.require_start_pose:
                self._problem(out, 'odom_lag', f'scan {scan.scan_id} dropped: no odometry '
                              'from its start')
                continue
            out.scans.append(self.release(scan, pose))

    def release(self, scan: Scan, pose: Pose2D | None) -> ReadyScan:
        """``scan``, complete at odom ``pose`` (None: unknown), released: marked repeated when
        it has the code and the pose of the last scan released with a pose. The path of every
        scan :meth:`add_read` completes; a caller with scans that need no assembling (the
        evaluator's) releases them here."""
        last = self._last
        repeated = (last is not None and pose is not None and not moved(last[0], pose)
                    and np.array_equal(last[1], scan.code))
        if repeated:
            self.counters['repeated_scans'] += 1
        elif pose is not None:
            self._last = (pose, scan.code.copy())
        return ReadyScan(scan, pose, repeated)
