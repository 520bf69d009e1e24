"""approach_monitor records the motion executor's report of each window (motion_result)
in its run record and JSON, and its summary says how many windows were done / aborted."""

from __future__ import annotations

import json
import math

from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rfid_bringup.approach_monitor import ApproachMonitor, command_sample, result_sample
from rfid_core.run_data import PoseSample
from rfid_core.run_monitor import RunMonitor
from rfid_core.run_record import RunRecord
from rfid_interfaces.msg import MotionCommand, MotionResult
from rfid_ros.testing import stop_spinning, wait_until, wait_while_spinning

NS = '/t_mres_monitor'
TIMEOUT = 20.0


def _command(scan_id: int, t: float, move: bool = True) -> MotionCommand:
    cmd = MotionCommand(scan_id=scan_id)
    cmd.header.stamp.sec = int(t)
    if move:
        cmd.mode, cmd.heading, cmd.distance, cmd.duration = MotionCommand.MOVE, 0.2, 0.5, 4.0
    else:
        cmd.mode, cmd.outcome, cmd.reason = (MotionCommand.STOP, MotionCommand.OUTCOME_ARRIVED,
                                             'arrived')
    return cmd


def _result(scan_id: int, status: int, reason: int, turn: float, dist: float
            ) -> MotionResult:
    return MotionResult(scan_id=scan_id, status=status, reason=reason, executed_turn=turn,
                        executed_distance=dist, elapsed=3.0)


def test_each_windows_result_is_recorded_and_summarised(context, tmp_path, capsys):
    monitor = ApproachMonitor(context=context, namespace=NS, parameter_overrides=[
        Parameter('output_dir', value=str(tmp_path)), Parameter('target_x', value=2.0),
        Parameter('target_y', value=0.0)])
    src = Node('fake_system', context=context, namespace=NS)
    pose = src.create_publisher(PoseStamped, 'ground_truth/pose', 10)
    cmd = src.create_publisher(MotionCommand, 'cmd_motion', 10)
    res = src.create_publisher(MotionResult, 'motion_result', 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(monitor)
    executor.add_node(src)
    try:
        wait_while_spinning(executor, lambda: True, 0.0)
        assert wait_until(lambda: pose.get_subscription_count() and cmd.get_subscription_count()
                          and res.get_subscription_count(), TIMEOUT)
        truth = PoseStamped()
        truth.pose.orientation.w = 1.0
        pose.publish(truth)
        assert wait_until(lambda: monitor.connected, TIMEOUT)
        windows = monitor.record.windows
        cmd.publish(_command(1, 1.0))
        assert wait_until(lambda: len(windows) == 1, TIMEOUT)
        res.publish(_result(1, MotionResult.STATUS_DONE, MotionResult.REASON_NONE, 0.2, 0.495))
        assert wait_until(lambda: windows[0].motion_status == 'done', TIMEOUT)
        # A report that comes before its command (two topics) still finds its window.
        res.publish(_result(2, MotionResult.STATUS_ABORTED, MotionResult.REASON_ODOM_STALE,
                            0.1, 0.25))
        res.publish(_result(77, 200, 99, math.nan, math.nan))  # of no window: kept aside
        cmd.publish(_command(2, 6.0))
        assert wait_until(lambda: len(windows) == 2, TIMEOUT)
        cmd.publish(_command(3, 11.0))
        assert wait_until(lambda: len(windows) == 3, TIMEOUT)
        res.publish(_result(3, MotionResult.STATUS_ABORTED, MotionResult.REASON_DURATION,
                            0.2, 0.4))
        res.publish(_result(3, MotionResult.STATUS_DONE, MotionResult.REASON_NONE, 0.2, 0.5))
        assert wait_until(lambda: windows[2].motion_status == 'aborted', TIMEOUT)
        cmd.publish(_command(4, 12.0))  # a window the executor never reported
        assert wait_until(lambda: len(windows) == 4, TIMEOUT)
        cmd.publish(_command(0, 16.0, move=False))
        assert wait_until(lambda: monitor.done, TIMEOUT)
    finally:
        stop_spinning(executor)
        monitor.destroy_node()
        src.destroy_node()
    got = [(w.motion_status, w.motion_reason, w.executed_turn, w.executed_distance)
           for w in windows]
    assert got[:3] == [('done', 'none', 0.2, 0.495), ('aborted', 'odom_stale', 0.1, 0.25),
                       ('aborted', 'duration', 0.2, 0.4)]  # the first report of a window
    assert got[3][:2] == ('', '') and math.isnan(got[3][3])
    data = json.loads((tmp_path / 'run.json').read_text())
    assert [w['motion_status'] for w in data['windows']] == ['done', 'aborted', 'aborted', '']
    assert data['windows'][1]['executed_distance'] == 0.25
    out = capsys.readouterr().out
    assert ('Windows executed: 1 done, 2 aborted (duration 1, odom_stale 1), 1 not reported.'
            in out)


def test_an_unknown_status_is_recorded_as_such():
    monitor = RunMonitor((1.0, 0.0), 0.3)
    monitor.pose(PoseSample(0.0, 0.0, 0.0, 0.0))
    monitor.command(command_sample(_command(5, 1.0)))
    monitor.result(result_sample(_result(5, 200, 99, 0.0, 0.0)))
    w = monitor.record.windows[0]
    assert (w.motion_status, w.motion_reason) == ('unknown 200', 'unknown 99')
    rec = RunRecord((1.0, 0.0), 0.3, windows=[w])
    assert rec.motion_summary() == 'Windows executed: 0 done, 0 aborted, 1 unknown 200.'
    # A record without any report (the evaluator's) says nothing of them.
    assert RunRecord((1.0, 0.0), 0.3).motion_summary() == ''


def test_the_readers_turns_are_not_windows_and_one_truth_source_is_kept(context, tmp_path):
    """With pointing: base the reader's turns share cmd_motion with the planner's windows;
    two simulators on one ground_truth/pose would add both robots' poses into one path."""
    # Simulated time without a /clock stays at 0: the monitor's timeout never comes.
    monitor = ApproachMonitor(context=context, namespace=NS + '_two', parameter_overrides=[
        Parameter('target_x', value=2.0), Parameter('target_y', value=0.0),
        Parameter('quiet', value=True), Parameter('use_sim_time', value=True)])
    src = Node('fake_system', context=context, namespace=NS + '_two')
    other = Node('second_sim', context=context, namespace=NS + '_two')
    pose = src.create_publisher(PoseStamped, 'ground_truth/pose', 10)
    pose2 = other.create_publisher(PoseStamped, 'ground_truth/pose', 10)
    cmd = src.create_publisher(MotionCommand, 'cmd_motion', 10)
    executor = SingleThreadedExecutor(context=context)
    for n in (monitor, src, other):
        executor.add_node(n)

    def truth(x: float, t: float) -> PoseStamped:
        msg = PoseStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(t), int((t % 1) * 1e9)
        msg.pose.position.x, msg.pose.orientation.w = x, 1.0
        return msg

    try:
        wait_while_spinning(executor, lambda: True, 0.0)
        assert wait_until(lambda: pose.get_subscription_count() and cmd.get_subscription_count()
                          and pose2.get_subscription_count(), TIMEOUT)
        for k in range(30):  # the first source runs before the second starts
            pose.publish(truth(0.0, 0.05 * k))
        assert wait_until(lambda: monitor.connected, TIMEOUT)
        turn = _command(1, 1.0)
        turn.reason = 'reader turn 5f3a-1'
        cmd.publish(turn)
        cmd.publish(_command(1, 2.0))
        assert wait_until(lambda: len(monitor.record.windows) == 1, TIMEOUT)
        for k in range(40):  # 0.4 m forward, while a robot 5 m away publishes too
            x = 0.01 * (k + 1)
            pose2.publish(truth(5.0, 2.0 + 0.05 * k))
            pose.publish(truth(x, 2.0 + 0.05 * k))
            # Paced: a queue of 10 would drop samples of a burst.
            assert wait_until(lambda x=x: monitor.record.path[-1][1] >= x - 1e-9, TIMEOUT), (
                k, monitor._pose_seq, monitor.ignored, monitor.record.path[-3:])
    finally:
        stop_spinning(executor)
        for n in (monitor, src, other):
            n.destroy_node()
    assert len(monitor.record.windows) == 1 and monitor.ignored['reader_turns'] == 1
    assert monitor.ignored['other_truth_poses'] > 0
    assert max(x for _, x, _ in monitor.record.path) < 0.5
    assert abs(monitor.record.path_length() - 0.4) < 0.02, monitor.record.path_length()
