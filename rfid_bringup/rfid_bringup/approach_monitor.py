"""approach_monitor: watches an approach (estimates, commands, ground truth) and records it.

Prints one line per window and the outcome; with ``output_dir`` set it writes the record as
JSON and the trajectory as PNG when the approach ends. Each window's report of the motion
executor (``motion_result``: status, reason, executed turn and distance) goes into its
record, and the summary says how many windows were done, aborted (and why) or refused. The
reader's own turns (base pointing) are no windows of the approach and are left out.
"""

from __future__ import annotations

import math
from pathlib import Path
import sys

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node

from rfid_core.kinematics import Pose2D, target_in_base, yaw_from_quaternion
from rfid_core.run_data import final_outcome
from rfid_core.run_record import plot_run, RunRecord, window_line, WindowRecord
from rfid_interfaces.msg import MotionCommand, MotionResult, TargetEstimate
from rfid_mpc_planner.config import MpcConfig
from rfid_reader_driver.arbitration import TURN_REASON
from rfid_ros import convert
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters

PARAMS = (
    Param('target_x', 1.2, 'x of the tag in the world frame (m).', -1e4, 1e4),
    Param('target_y', -1.5, 'y of the tag in the world frame (m).', -1e4, 1e4),
    Param('eps', MpcConfig.eps, "Stop radius the approach is judged by (m; the planner's "
          'default).', 0.01, 10.0),
    Param('timeout', 600.0, 'The approach fails if not over after this long (s, sim time).',
          1.0, 1e6),
    Param('output_dir', '', 'Where to write run.json and run.png; empty: nowhere.'),
    Param('quiet', False, 'Do not print the per-window lines.'),
)

# MotionResult's values as the record's words (an unknown value: 'unknown <n>').
_STATUS_NAMES = ('DONE', 'ABORTED', 'REFUSED')
_REASON_NAMES = tuple(n.removeprefix('REASON_') for n in dir(MotionResult)
                      if n.startswith('REASON_'))
STATUS_WORDS = {getattr(MotionResult, f'STATUS_{n}'): n.lower() for n in _STATUS_NAMES}
REASON_WORDS = {getattr(MotionResult, f'REASON_{n}'): n.lower() for n in _REASON_NAMES}
# Reports kept for windows whose command has not been seen yet.
_RESULT_MEMORY = 100


def is_reader_turn(msg: MotionCommand) -> bool:
    """True for a MOVE the reader sent to point the antenna (pointing: base), marked in its
    reason by rfid_reader_driver.arbitration: a scan, not a window of the plan."""
    return msg.mode == MotionCommand.MOVE and msg.reason.startswith(TURN_REASON)


def same_source(last: int | None, seq: int | None) -> bool:
    """Whether a pose numbered ``seq`` by its publisher can continue the source whose last
    pose was ``last``: each publisher numbers its messages 1, 2, ... (lost samples leave
    gaps); a second publisher on the topic interleaves numbers of its own, which go back.
    Unknown numbers (an rmw without them) pass."""
    return last is None or seq is None or seq > last


def note_result(w: WindowRecord, msg: MotionResult) -> None:
    """Record the executor's report ``msg`` of window ``w``."""
    w.motion_status = STATUS_WORDS.get(msg.status, f'unknown {msg.status}')
    w.motion_reason = REASON_WORDS.get(msg.reason, f'unknown {msg.reason}')
    w.executed_turn = float(msg.executed_turn)
    w.executed_distance = float(msg.executed_distance)


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _yaw(q) -> float:
    return yaw_from_quaternion(q.x, q.y, q.z, q.w)


class ApproachMonitor(Node):
    """Records one approach until the planner stops it or the timeout passes."""

    def __init__(self, **kwargs) -> None:
        super().__init__('approach_monitor', **kwargs)
        self.params = Parameters(self, PARAMS)
        p = self.params
        self.record = RunRecord((p['target_x'], p['target_y']), p['eps'])
        self.done = False
        self._pose: Pose2D | None = None
        self._estimates: dict[int, TargetEstimate] = {}
        self._t0: float | None = None  # first command: the approach's clock starts
        self._sim_start: float | None = None
        self._pending: list[WindowRecord] = []
        self._results: dict[int, MotionResult] = {}  # reports of windows not yet recorded
        self._turns: dict[tuple[int, int], None] = {}  # the reader's turns: (scan, stamp ns)
        self._pose_seq: int | None = None  # the ground-truth source's last sequence number
        # What was not taken into the record: the reader's turns (not windows) and poses of
        # a second ground-truth source (two simulators on one topic).
        self.ignored = {'reader_turns': 0, 'other_truth_poses': 0}
        self.create_subscription(PoseStamped, 'ground_truth/pose', self._on_pose, 10)
        self.create_subscription(TargetEstimate, 'rfid/estimate', self._on_estimate, 10)
        self.create_subscription(MotionCommand, 'cmd_motion', self._on_command, 10)
        self.create_subscription(MotionResult, 'motion_result', self._on_result, 10)
        self.create_timer(0.5, self._check_timeout)

    @property
    def connected(self) -> bool:
        """True once the ground truth of the base is arriving."""
        return self._pose is not None

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_pose(self, msg: PoseStamped, info: dict) -> None:
        seq = info.get('publication_sequence_number') if isinstance(info, dict) else None
        if not same_source(self._pose_seq, seq):
            # One source: the first heard. A lone publisher that starts again is taken anew.
            if self.count_publishers('ground_truth/pose') > 1:
                if self.ignored['other_truth_poses'] == 0:
                    self.get_logger().warning(
                        'two sources of ground_truth/pose: keeping the first, ignoring the '
                        'other (counted in the record)')
                self.ignored['other_truth_poses'] += 1
                return
        self._pose_seq = seq
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self._pose = Pose2D(msg.pose.position.x, msg.pose.position.y, _yaw(msg.pose.orientation))
        if self._sim_start is None:
            self._sim_start = t
        if self._t0 is not None and not self.done:
            self.record.note_pose(t, self._pose)

    def _on_estimate(self, msg: TargetEstimate) -> None:
        self._estimates[msg.scan_id] = msg
        while len(self._estimates) > 100:
            self._estimates.pop(next(iter(self._estimates)))
        self._flush()

    def _flush(self) -> None:
        # Topics are delivered independently: a command may arrive before the estimate it
        # was planned from, so its window is completed and printed once both are here.
        while self._pending and self._pending[0].scan_id in self._estimates:
            w = self._pending.pop(0)
            est = self._estimates[w.scan_id]
            if w.window == 1:
                self.record.first_scan_start = convert.seconds(est.scan_start)
            w.est_range, w.est_bearing = est.range, est.bearing
            w.est_range_stddev, w.est_bearing_stddev = est.range_stddev, est.bearing_stddev
            if not self.params['quiet']:
                print(window_line(w), flush=True)

    def _on_result(self, msg: MotionResult) -> None:
        if self.done or (msg.scan_id, _ns(msg.command_stamp)) in self._turns:
            return  # the reader's own turn (base pointing) is no window of the approach
        # The latest window of that scan (a command and its report may cross on the wire).
        for w in reversed(self.record.windows):
            if w.scan_id == msg.scan_id:
                if not w.motion_status:
                    note_result(w, msg)
                return
        self._results[msg.scan_id] = msg
        while len(self._results) > _RESULT_MEMORY:
            self._results.pop(next(iter(self._results)))

    def _on_command(self, msg: MotionCommand) -> None:
        if is_reader_turn(msg):
            self.ignored['reader_turns'] += 1
            key = (msg.scan_id, _ns(msg.header.stamp))
            self._turns[key] = None
            while len(self._turns) > _RESULT_MEMORY:
                self._turns.pop(next(iter(self._turns)))
            early = self._results.get(msg.scan_id)
            if early is not None and _ns(early.command_stamp) == key[1]:
                del self._results[msg.scan_id]
            return
        if self.done or self._pose is None:
            return
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if msg.mode == MotionCommand.STOP:
            outcome = final_outcome(msg.mode, msg.outcome)
            if outcome is not None:
                self.record.final_pose = (self._pose.x, self._pose.y, self._pose.yaw)
                self._end_at(t)
                self._finish(outcome, msg.reason)
            return
        r, b = target_in_base(self._pose, *self.record.target)
        if self._t0 is None:
            self._t0 = t
            self.record.start_time = t
            self.record.note_pose(t, self._pose)
        w = WindowRecord(len(self.record.windows) + 1, t - (self._t0 or 0.0), msg.scan_id,
                         math.nan, math.nan, math.nan, math.nan,
                         msg.heading, msg.distance, msg.next_heading, msg.next_distance, r, b,
                         (self._pose.x, self._pose.y, self._pose.yaw))
        early = self._results.pop(msg.scan_id, None)
        if early is not None:
            note_result(w, early)
        self.record.windows.append(w)
        self._pending.append(w)
        self._flush()

    def _end_at(self, t: float) -> None:
        """The approach ends at the stamp of its STOP, as the bag's record of it does: poses
        stamped later (delivered before the STOP) are not part of it."""
        rec = self.record
        if self._t0 is None or not math.isfinite(t) or t < self._t0:
            return
        while len(rec.path) > 1 and rec.path[-1][0] > t:
            rec.path.pop()
        ranges = [math.hypot(rec.target[0] - x, rec.target[1] - y) for _, x, y in rec.path]
        rec.final_true_range, rec.closest_approach = ranges[-1], min(ranges)
        rec.elapsed = t - self._t0

    def _check_timeout(self) -> None:
        if not self.done and self._sim_start is not None \
                and self._now() - self._sim_start > self.params['timeout']:
            self._finish('timeout', f'not over after {self.params["timeout"]:.0f} s')

    def _finish(self, outcome: str, reason: str) -> None:
        self._flush()
        for w in self._pending:
            if not self.params['quiet']:
                print(window_line(w) + '  (estimate not received)', flush=True)
        self._pending = []
        self.record.outcome = outcome
        self.record.reason = '' if outcome == 'arrived' else reason
        self.done = True
        out = self.params['output_dir']
        if out:
            Path(out).mkdir(parents=True, exist_ok=True)
            self.record.to_json(Path(out) / 'run.json')
            plot_run(self.record, Path(out) / 'run.png')
        if not self.params['quiet']:
            print(self.record.summary(), flush=True)
            if self.ignored['other_truth_poses']:
                print(f'Not in the record: {self.ignored["other_truth_poses"]} poses of a '
                      'second ground_truth/pose source.', flush=True)


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_bringup approach_monitor`."""
    return run_node(ApproachMonitor, 'approach_monitor', args)


if __name__ == '__main__':
    sys.exit(main())
