"""planner_node hears the motion executor's reports (motion_result) of its windows.

A fake executor answers each MOVE of the planner with a MotionResult: the first window
ABORTED (odometry stale), the rest DONE; between them it sends malformed reports (an
unknown status, NaN executed values) and one of a scan the planner never planned from.
"""

from __future__ import annotations

import math

from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.node import Node
from test_planner_node import _wait, Harness

from rfid_interfaces.msg import MotionCommand, MotionResult


class FakeExecutor(Node):
    """Reports every MOVE on cmd_motion: window 1 aborted, the others done."""

    def __init__(self, context, namespace: str) -> None:
        super().__init__('fake_executor', context=context, namespace=namespace)
        self.pub = self.create_publisher(MotionResult, 'motion_result', 10)
        self.moves = 0
        self.create_subscription(MotionCommand, 'cmd_motion', self._on_command, 10)

    def _result(self, cmd: MotionCommand, **fields) -> MotionResult:
        msg = MotionResult(scan_id=cmd.scan_id, heading=cmd.heading, distance=cmd.distance,
                           duration=cmd.duration, executed_turn=cmd.heading,
                           executed_distance=cmd.distance, elapsed=0.1)
        msg.command_stamp = cmd.header.stamp
        msg.header.stamp = self.get_clock().now().to_msg()
        for k, v in fields.items():
            setattr(msg, k, v)
        return msg

    def _on_command(self, cmd: MotionCommand) -> None:
        if cmd.mode != MotionCommand.MOVE:
            return
        self.moves += 1
        # Malformed first: they must change nothing, the real report after them still counts.
        self.pub.publish(self._result(cmd, status=9))
        self.pub.publish(self._result(cmd, executed_distance=math.nan,
                                      status=MotionResult.STATUS_DONE))
        self.pub.publish(self._result(cmd, scan_id=(cmd.scan_id + 100_000) & 0xFFFFFFFF,
                                      status=MotionResult.STATUS_DONE))
        if self.moves == 1:
            self.pub.publish(self._result(cmd, status=MotionResult.STATUS_ABORTED,
                                          reason=MotionResult.REASON_ODOM_STALE,
                                          executed_turn=0.05, executed_distance=0.125))
        else:
            self.pub.publish(self._result(cmd, status=MotionResult.STATUS_DONE,
                                          reason=MotionResult.REASON_NONE))


@pytest.fixture
def rig(context, fast_thread_switching):
    h = Harness(context, '/t_mres_results')
    fake = FakeExecutor(context, '/t_mres_results')
    h.executor.add_node(fake)
    yield h, fake
    h.close()  # stops the spinning first
    fake.destroy_node()


def test_the_executors_reports_are_counted_warned_and_in_the_feedback(rig):
    h, fake = rig
    counters = h.planner.health.counters
    response = h.result(h.send())
    assert response.status == GoalStatus.STATUS_SUCCEEDED
    windows = response.result.windows
    assert windows >= 2
    # Every window's real report counted by its status (and reason) once.
    assert _wait(lambda: counters['windows.done'] == windows - 1)
    assert counters['windows.aborted.odom_stale'] == 1
    # Each window's unknown status and NaN distance: ignored; the foreign scan: unknown.
    assert _wait(lambda: counters['bad_motion_results'] == 2 * windows)
    assert _wait(lambda: counters['unknown_window_results'] == windows)
    # The aborted first window reached the action's client as typed values.
    aborted = [fb for fb in h.feedback
               if fb.last_result.status == MotionResult.STATUS_ABORTED]
    assert aborted and all(fb.result_window == 1 for fb in aborted)
    assert aborted[0].last_result.reason == MotionResult.REASON_ODOM_STALE
    assert aborted[0].last_result.executed_distance == 0.125
    done = [fb for fb in h.feedback if fb.last_result.status == MotionResult.STATUS_DONE]
    assert done and {fb.result_window for fb in done} <= set(range(2, windows + 1))
    # No feedback names a malformed report.
    assert all(fb.last_result.status in (MotionResult.STATUS_NONE, MotionResult.STATUS_DONE,
                                         MotionResult.STATUS_ABORTED) for fb in h.feedback)
    assert all(math.isfinite(fb.last_result.executed_distance) for fb in h.feedback)


def test_the_counts_are_on_diagnostics(rig):
    h, _ = rig
    assert h.result(h.send()).status == GoalStatus.STATUS_SUCCEEDED
    seen: dict[str, str] = {}

    def on_diag(msg) -> None:
        for s in msg.status:
            if 'planner' in s.name:
                seen.update({kv.key: kv.value for kv in s.values})

    h.fake.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    assert _wait(lambda: seen.get('count.windows.aborted.odom_stale') == '1')
    assert int(seen['count.windows.done']) >= 1
    assert int(seen.get('count.unknown_window_results', '0')) >= 1


def test_a_window_ends_when_the_executor_reports_it(context, fast_thread_switching):
    """Windows of 30 s whose motion the executor reports at once: the planner plans each next
    window from the first scan after the report, so the approach ends within seconds, long
    before a single window's duration."""
    # 0.6 m a window at most: 2 m take several
    h = Harness(context, '/t_mres_window_end', window=30.0, max_speed=0.02,
                estimate_timeout=60.0)
    fake = FakeExecutor(context, '/t_mres_window_end')
    h.executor.add_node(fake)
    try:
        response = h.result(h.send())  # within the rig's 20 s
        assert response.status == GoalStatus.STATUS_SUCCEEDED
        assert response.result.windows >= 3
        assert all(m.duration == 30.0 for m in h.fake.moves_sent())
    finally:
        h.close()
        fake.destroy_node()
