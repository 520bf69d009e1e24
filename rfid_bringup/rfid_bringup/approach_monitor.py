"""approach_monitor: watches an approach (estimates, commands, ground truth) and records it.

Prints one line per window and the outcome; with ``output_dir`` set it writes the record as
JSON and the trajectory as PNG when the approach ends. Each window's report of the motion
executor (``motion_result``: status, reason, executed turn and distance) goes into its
record, and the summary says how many windows were done, aborted (and why) or refused. The
reader's own turns (base pointing) are no windows of the approach and are left out.
"""

from __future__ import annotations

from pathlib import Path
import sys

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node

from rfid_core.kinematics import yaw_from_quaternion
from rfid_core.run_data import CommandSample, EstimateSample, PoseSample
from rfid_core.run_monitor import ResultSample, RunMonitor
from rfid_core.run_record import plot_run, RunRecord, window_line, WindowRecord
from rfid_interfaces.msg import MotionCommand, MotionResult, TargetEstimate
from rfid_mpc_planner.config import MpcConfig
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


def same_source(last: int | None, seq: int | None) -> bool:
    """Whether a pose numbered ``seq`` by its publisher can continue the source whose last
    pose was ``last``: each publisher numbers its messages 1, 2, ... (lost samples leave
    gaps); a second publisher on the topic interleaves numbers of its own, which go back.
    Unknown numbers (an rmw without them) pass."""
    return last is None or seq is None or seq > last


def result_sample(msg: MotionResult) -> ResultSample:
    """The executor's report as the monitor core takes it."""
    return ResultSample(int(msg.scan_id), convert.nanoseconds(msg.command_stamp),
                        STATUS_WORDS.get(msg.status, f'unknown {msg.status}'),
                        REASON_WORDS.get(msg.reason, f'unknown {msg.reason}'),
                        float(msg.executed_turn), float(msg.executed_distance))


def command_sample(msg: MotionCommand) -> CommandSample:
    """A command as the monitor core takes it."""
    return CommandSample(convert.seconds(msg.header.stamp), int(msg.mode), int(msg.outcome),
                         float(msg.heading), float(msg.distance), float(msg.duration),
                         float(msg.next_heading), float(msg.next_distance), int(msg.scan_id),
                         str(msg.reason))


def estimate_sample(msg: TargetEstimate) -> EstimateSample:
    """An estimate as the monitor core takes it."""
    return EstimateSample(convert.seconds(msg.header.stamp), int(msg.scan_id), bool(msg.found),
                          float(msg.range), float(msg.bearing), float(msg.range_stddev),
                          float(msg.bearing_stddev), str(msg.method),
                          convert.seconds(msg.scan_start))


class ApproachMonitor(Node):
    """Records one approach until the planner stops it or the timeout passes (the record's
    logic: :class:`rfid_core.run_monitor.RunMonitor`)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('approach_monitor', **kwargs)
        self.params = Parameters(self, PARAMS)
        p = self.params
        self.monitor = RunMonitor((p['target_x'], p['target_y']), p['eps'])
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
    def record(self) -> RunRecord:
        return self.monitor.record

    @property
    def done(self) -> bool:
        return self.monitor.done

    @property
    def connected(self) -> bool:
        """True once the ground truth of the base is arriving."""
        return self.monitor.pose_now is not None

    def _now(self) -> float:
        return convert.clock_seconds(self.get_clock())

    def _print(self, windows: list[WindowRecord], note: str = '') -> None:
        if not self.params['quiet']:
            for w in windows:
                print(window_line(w) + note, flush=True)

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
        q = msg.pose.orientation
        self.monitor.pose(PoseSample(convert.seconds(msg.header.stamp), msg.pose.position.x,
                                     msg.pose.position.y,
                                     yaw_from_quaternion(q.x, q.y, q.z, q.w)))

    def _on_estimate(self, msg: TargetEstimate) -> None:
        self._print(self.monitor.estimate(estimate_sample(msg)))

    def _on_result(self, msg: MotionResult) -> None:
        self.monitor.result(result_sample(msg))

    def _on_command(self, msg: MotionCommand) -> None:
        was_done = self.done
        windows = self.monitor.command(command_sample(msg),
                                       convert.nanoseconds(msg.header.stamp))
        self.ignored['reader_turns'] = self.monitor.reader_turns
        if self.done and not was_done:
            self._finished(windows)
        else:
            self._print(windows)

    def _check_timeout(self) -> None:
        start = self.monitor.first_pose_time
        if not self.done and start is not None \
                and self._now() - start > self.params['timeout']:
            self._finished(self.monitor.finish(
                'timeout', f'not over after {self.params["timeout"]:.0f} s'))

    def _finished(self, unfinished: list[WindowRecord]) -> None:
        self._print(unfinished, '  (estimate not received)')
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
