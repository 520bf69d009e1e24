"""The guided calibration node against an executor that refuses or stops short: the step
goes again on newer odometry, from where odometry says the robot is, a bounded number of
times, and then ends the run.

One process: the node, and a peer that publishes odometry and answers every MOVE on
``cmd_motion`` with a refusal (as the motion executor does for odometry it judges stale), or
with an abort part way.
"""

from __future__ import annotations

import math

from nav_msgs.msg import Odometry
import pytest
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rfid_interfaces.msg import MotionCommand, MotionResult
from rfid_localizer import guided_calibration_node as gcn
from rfid_ros.qos import liveliness_qos
from rfid_ros.testing import stop_spinning, wait_until, wait_while_spinning

NAMESPACE = '/t_guided_calibration_refused'
TIMEOUT = 20.0


class RefusingExecutor(Node):
    """Odometry at 20 Hz, and a refusal for every MOVE (all kept, in order)."""

    def __init__(self, context) -> None:
        super().__init__('refusing_executor', namespace=NAMESPACE, context=context)
        self.moves: list[MotionCommand] = []
        self._odom = self.create_publisher(Odometry, 'odom', 10)
        self._result = self.create_publisher(MotionResult, 'motion_result', 10)
        self.create_subscription(MotionCommand, 'cmd_motion', self._on_command,
                                 liveliness_qos(0.0))
        self.create_timer(0.05, self._publish_odom)

    def _publish_odom(self) -> None:
        msg = Odometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = 'odom'
        msg.pose.pose.orientation.w = 1.0
        self._odom.publish(msg)

    def _on_command(self, cmd: MotionCommand) -> None:
        if cmd.mode != MotionCommand.MOVE:
            return
        self.moves.append(cmd)
        result = MotionResult(
            status=MotionResult.STATUS_REFUSED, reason=MotionResult.REASON_INVALID,
            command_stamp=cmd.header.stamp, heading=cmd.heading, distance=cmd.distance,
            duration=cmd.duration, message='no fresh odometry (none for 0.65 s)')
        result.header.stamp = self.get_clock().now().to_msg()
        self._result.publish(result)


def test_a_refused_move_is_sent_again_then_ends_the_run(context, tmp_path):
    peer = RefusingExecutor(context)
    out = tmp_path / 'cal.yaml'
    node = gcn.GuidedCalibrationNode(namespace=NAMESPACE, context=context, parameter_overrides=[
        Parameter('output', value=str(out)), Parameter('tag_distance', value=2.0),
        # the first step a move (a turn to the first heading), not a scan
        Parameter('headings', value=[0.5, -0.5])])
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(peer)
    executor.add_node(node)
    try:
        assert wait_while_spinning(executor, lambda: node.exit_code is not None, TIMEOUT)
        assert wait_until(lambda: len(peer.moves) == 1 + gcn.MOVE_RETRIES, TIMEOUT)
    finally:
        stop_spinning(executor)
        node.destroy_node()
        peer.destroy_node()
    # The same move each time, each a command of its own; then the run ends and writes nothing.
    assert len({(m.heading, m.distance) for m in peer.moves}) == 1
    assert len({(m.header.stamp.sec, m.header.stamp.nanosec) for m in peer.moves}) == 3
    assert node.exit_code == gcn.EXIT_FAILED
    assert 'the executor ended move 0' in node.message and 'no fresh odometry' in node.message
    assert not out.exists()


class StallingExecutor(RefusingExecutor):
    """A base that turns: the first MOVE stops part way, reported aborted with 0.4 of its
    turn done, and the base turns on for COAST s after the report (decelerating) to 0.6 of
    it; every later MOVE is done in full at once."""

    COAST = 0.5

    def __init__(self, context) -> None:
        self.yaw = 0.0
        self._coast: tuple[float, float, float] | None = None  # (from, to, until)
        super().__init__(context)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _publish_odom(self) -> None:
        msg = Odometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = 'odom'
        if self._coast is not None:
            start, end, until = self._coast
            left = until - self._now()
            if left > 0.0:
                self.yaw = end - (end - start) * left / self.COAST
                msg.twist.twist.angular.z = (end - start) / self.COAST
            else:
                self.yaw, self._coast = end, None
        msg.pose.pose.orientation.z = math.sin(self.yaw / 2.0)
        msg.pose.pose.orientation.w = math.cos(self.yaw / 2.0)
        self._odom.publish(msg)

    def _on_command(self, cmd: MotionCommand) -> None:
        if cmd.mode != MotionCommand.MOVE:
            return
        self.moves.append(cmd)
        first = len(self.moves) == 1
        if first:
            self.yaw += 0.4 * cmd.heading
            self._coast = (self.yaw, self.yaw + 0.2 * cmd.heading, self._now() + self.COAST)
        else:
            self.yaw += cmd.heading
        result = MotionResult(
            status=MotionResult.STATUS_ABORTED if first else MotionResult.STATUS_DONE,
            reason=MotionResult.REASON_SAFETY_STOP if first else MotionResult.REASON_NONE,
            command_stamp=cmd.header.stamp, heading=cmd.heading, distance=cmd.distance,
            duration=cmd.duration, executed_turn=(0.4 if first else 1.0) * cmd.heading,
            message='stalled' if first else '')
        result.header.stamp = self.get_clock().now().to_msg()
        self._result.publish(result)


def test_an_aborted_move_goes_again_from_where_odometry_says_the_robot_is(context, tmp_path):
    peer = StallingExecutor(context)
    node = gcn.GuidedCalibrationNode(namespace=NAMESPACE, context=context, parameter_overrides=[
        Parameter('output', value=str(tmp_path / 'cal.yaml')),
        Parameter('tag_distance', value=2.0), Parameter('headings', value=[0.5, -0.5])])
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(peer)
    executor.add_node(node)
    try:
        assert wait_while_spinning(executor, lambda: len(peer.moves) >= 2, TIMEOUT)
    finally:
        stop_spinning(executor)
        node.destroy_node()
        peer.destroy_node()
    first, again = peer.moves[:2]
    assert abs(first.heading) > 0.1
    # The rest of the turn from where the base came to rest (0.4 of it), not as the report
    # has it (0.6 left), nor from odometry while it still turned on (between the two).
    assert again.heading == pytest.approx(0.4 * first.heading, abs=0.02)
    assert node.exit_code is None  # the retry went out; the run goes on
