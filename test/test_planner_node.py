"""planner_node against a fake localizer: the approach_tag action, search, plan, bad input.

The fake localizer publishes a TargetEstimate every 50 ms, stamped with its clock's now (the
planner then accepts the first one whose scan started after its last window ended), and moves
the tag relative to the robot as each MOVE command says.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import math
import threading
import time

from action_msgs.msg import GoalStatus
from conftest import wait_while_spinning
from nav_msgs.msg import Path
import pytest
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rfid_core.kinematics import relative_after
from rfid_interfaces.action import ApproachTag
from rfid_interfaces.msg import MotionCommand, TargetEstimate
from rfid_mpc_planner.planner_node import PlannerNode

TIMEOUT = 20.0


class FakeLocalizer(Node):
    """Publishes the tag's true (range, bearing); the robot does exactly what it is told."""

    def __init__(self, context, namespace: str, r: float, b: float, found: bool = True,
                 moves: bool = True) -> None:
        super().__init__('fake_localizer', context=context, namespace=namespace)
        self.r, self.b, self.found, self.moves = r, b, found, moves
        self.override: TargetEstimate | None = None
        self.commands: list[MotionCommand] = []
        self.paths: list[Path] = []
        self.published = 0
        self._pub = self.create_publisher(TargetEstimate, 'rfid/estimate', 10)
        self.create_subscription(MotionCommand, 'cmd_motion', self._on_command, 10)
        self.create_subscription(Path, 'rfid/plan', self.paths.append, 10)
        self.client = ActionClient(self, ApproachTag, 'approach_tag')
        self.create_timer(0.05, self._tick)

    def _on_command(self, msg: MotionCommand) -> None:
        if msg.mode == MotionCommand.MOVE and self.moves:
            r, b = relative_after(self.r, self.b, msg.heading, msg.distance)
            self.r, self.b = float(r), float(b)
        self.commands.append(msg)

    def _tick(self) -> None:
        msg = self.override if self.override is not None else TargetEstimate()
        now = self.get_clock().now().to_msg()
        msg.header.stamp = now
        msg.header.frame_id = 'base_link'
        msg.scan_start = now
        msg.scan_id = self.published
        if self.override is None:
            msg.found = self.found
            msg.range = self.r if self.found else math.nan
            msg.bearing = self.b if self.found else math.nan
        self._pub.publish(msg)
        self.published += 1

    def moves_sent(self) -> list[MotionCommand]:
        return [c for c in list(self.commands) if c.mode == MotionCommand.MOVE]

    def stops_sent(self) -> list[MotionCommand]:
        return [c for c in list(self.commands) if c.mode == MotionCommand.STOP]


def _wait(condition: Callable[[], bool], timeout: float = TIMEOUT) -> bool:
    done = threading.Event()
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        done.wait(0.02)
    return condition()


class Harness:
    def __init__(self, context, namespace: str, r: float = 2.0, b: float = 0.4,
                 autostart: bool = False, single_threaded: bool = False, **kwargs) -> None:
        params = dict(window=0.2, autostart=autostart)
        params.update({k.replace('__', '.'): v for k, v in kwargs.items()
                       if k not in ('found', 'moves')})
        self.planner = PlannerNode(context=context, namespace=namespace, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        self.fake = FakeLocalizer(context, namespace, r, b, found=kwargs.get('found', True),
                                  moves=kwargs.get('moves', True))
        # run_node spins one thread; in-process systems spin several.
        self.executor = (SingleThreadedExecutor(context=context) if single_threaded
                         else MultiThreadedExecutor(num_threads=4, context=context))
        self.executor.add_node(self.planner)
        self.executor.add_node(self.fake)
        wait_while_spinning(self.executor, lambda: True, 0.0)
        self.feedback: list[ApproachTag.Feedback] = []

    def send(self, stop_radius: float = 0.0):
        assert self.fake.client.wait_for_server(timeout_sec=TIMEOUT)
        future = self.fake.client.send_goal_async(
            ApproachTag.Goal(epc='E200', stop_radius=stop_radius),
            feedback_callback=lambda fb: self.feedback.append(fb.feedback))
        assert _wait(future.done)
        return future.result()

    def result(self, handle):
        future = handle.get_result_async()
        assert _wait(future.done), 'no result'
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.planner.destroy_node()
        self.fake.client.destroy()
        self.fake.destroy_node()


@pytest.fixture
def harness(context, fast_thread_switching) -> Iterator[Callable[..., Harness]]:
    made: list[Harness] = []

    def make(*args, **kwargs) -> Harness:
        made.append(Harness(context, *args, **kwargs))
        return made[-1]

    yield make
    for h in made:
        h.close()


def _finite_and_within_limits(cmd: MotionCommand) -> bool:
    values = (cmd.heading, cmd.distance, cmd.duration, cmd.next_heading, cmd.next_distance,
              cmd.cost)
    if not all(math.isfinite(v) for v in values):
        return False
    if cmd.mode == MotionCommand.STOP:
        return True
    return abs(cmd.heading) <= math.pi and cmd.distance >= 0.0 and cmd.duration > 0.0


@pytest.mark.parametrize('single_threaded', [False, True], ids=['multi', 'single'])
def test_a_goal_approaches_until_inside_eps_and_succeeds(harness, single_threaded):
    h = harness(f'/t_planner_success_{int(single_threaded)}', single_threaded=single_threaded)
    assert _wait(lambda: h.fake.published >= 10)
    assert h.fake.commands == [], 'without autostart and goal the planner must idle'
    handle = h.send()
    assert handle.accepted
    response = h.result(handle)
    assert response.status == GoalStatus.STATUS_SUCCEEDED
    result = response.result
    assert result.success and result.reason == ''
    assert result.windows == len(h.fake.moves_sent()) >= 2
    assert result.final_estimate.found and result.final_estimate.range < 0.30
    assert h.fake.r < 0.30
    assert result.elapsed > 0.0
    assert _wait(lambda: h.fake.stops_sent())
    assert h.fake.stops_sent()[-1].reason == 'arrived'
    # The range shrank window by window, every command finite and within the limits.
    assert all(_finite_and_within_limits(c) for c in h.fake.commands)
    assert _wait(lambda: len(h.feedback) == result.windows)
    ranges = [fb.estimate.range for fb in h.feedback]
    assert ranges == sorted(ranges, reverse=True)
    assert [fb.window for fb in h.feedback] == list(range(1, result.windows + 1))
    assert h.planner.outcome == 'arrived' and not h.planner.active


def test_the_plan_is_published_as_a_path_in_the_base_frame(harness):
    h = harness('/t_planner_path', r=2.0, b=0.0)
    handle = h.send()
    assert h.result(handle).result.success
    assert _wait(lambda: len(h.fake.paths) == len(h.fake.moves_sent()))
    path, cmd = h.fake.paths[0], h.fake.moves_sent()[0]
    assert path.header.frame_id == 'base_link'
    assert len(path.poses) == 3
    start, first, second = (p.pose.position for p in path.poses)
    assert (start.x, start.y) == (0.0, 0.0)
    assert math.hypot(first.x, first.y) == pytest.approx(cmd.distance)
    assert math.hypot(second.x - first.x, second.y - first.y) == pytest.approx(
        cmd.next_distance)
    # Straight ahead: both windows drive toward the tag, short of it.
    assert first.x > 0.0 and first.x < second.x < 2.0


def test_a_goal_stop_radius_overrides_eps(harness):
    h = harness('/t_planner_radius', r=2.0, b=0.0)
    handle = h.send(stop_radius=1.0)
    response = h.result(handle)
    assert response.result.success
    assert 0.30 < response.result.final_estimate.range < 1.0
    assert 0.30 < h.fake.r < 1.0


@pytest.mark.parametrize('case, radius', [('nan', math.nan), ('inf', math.inf),
                                          ('standoff', 0.1), ('far', 12.0)])
def test_a_goal_with_a_bad_stop_radius_is_rejected(harness, case, radius):
    h = harness(f'/t_planner_bad_radius_{case}')
    assert not h.send(stop_radius=radius).accepted
    assert h.planner.health.counters['goals_rejected'] == 1
    assert not h.planner.active


@pytest.mark.parametrize('single_threaded', [False, True], ids=['multi', 'single'])
def test_cancel_stops_the_robot_and_ends_the_goal_canceled(harness, single_threaded):
    h = harness(f'/t_planner_cancel_{int(single_threaded)}', moves=False,
                single_threaded=single_threaded)
    handle = h.send()
    assert handle.accepted
    assert _wait(lambda: len(h.fake.moves_sent()) >= 2)
    cancel = handle.cancel_goal_async()
    assert _wait(cancel.done)
    assert len(cancel.result().goals_canceling) == 1
    response = h.result(handle)
    assert response.status == GoalStatus.STATUS_CANCELED
    assert not response.result.success
    assert _wait(lambda: h.fake.stops_sent())
    stop = h.fake.stops_sent()[0]
    assert stop.reason == 'cancelled'
    # Nothing moves the robot after the STOP.
    assert h.fake.commands[-1].mode == MotionCommand.STOP
    assert not h.planner.active


def test_a_second_goal_is_rejected_while_one_is_active(harness):
    h = harness('/t_planner_second', moves=False)
    first = h.send()
    assert first.accepted
    assert _wait(lambda: h.fake.moves_sent())
    second = h.send()
    assert not second.accepted
    assert h.planner.health.counters['goals_rejected'] == 1
    # The first goal is still being driven.
    n = len(h.fake.moves_sent())
    assert _wait(lambda: len(h.fake.moves_sent()) > n)
    cancel = first.cancel_goal_async()
    assert _wait(cancel.done)
    assert h.result(first).status == GoalStatus.STATUS_CANCELED
    # Once it is over, a new goal is accepted.
    third = h.send(stop_radius=5.0)
    assert third.accepted
    assert h.result(third).result.success


def test_a_tag_never_found_searches_then_fails_with_a_reason(harness):
    h = harness('/t_planner_not_found', found=False, search__max_legs=1)
    handle = h.send()
    response = h.result(handle)
    assert response.status == GoalStatus.STATUS_ABORTED
    result = response.result
    assert not result.success and result.reason == 'tag not found'
    assert not result.final_estimate.found
    moves = h.fake.moves_sent()
    # Look back, one leg, look back where it ended: then the search gives up.
    assert [m.distance for m in moves] == pytest.approx([0.0, 0.5, 0.0])
    assert [abs(m.heading) for m in moves] == pytest.approx([math.pi, 0.0, math.pi])
    assert result.windows == 3
    assert _wait(lambda: h.fake.stops_sent())
    assert h.fake.stops_sent()[-1].reason == 'tag not found'
    assert h.planner.health.counters['not_found'] == 3


@pytest.mark.parametrize('case, field, value', [
    ('nan_range', 'range', math.nan), ('inf_bearing', 'bearing', math.inf),
    ('nan_stddev', 'range_stddev', math.nan), ('negative_range', 'range', -1.0)])
def test_a_bad_estimate_is_ignored_and_counted(harness, case, field, value):
    h = harness(f'/t_planner_bad_{case}', autostart=True)
    bad = TargetEstimate(found=True, range=2.0, bearing=0.0)
    setattr(bad, field, value)
    h.fake.override = bad
    assert _wait(lambda: h.planner.health.counters['bad_estimates'] >= 5)
    assert h.fake.commands == []
    h.fake.override = None
    assert _wait(lambda: h.fake.moves_sent())
    assert all(_finite_and_within_limits(c) for c in h.fake.commands)


def test_autostart_approaches_without_a_goal(harness):
    h = harness('/t_planner_autostart', autostart=True)
    assert _wait(lambda: h.planner.outcome == 'arrived')
    assert h.fake.r < 0.30
    assert _wait(lambda: h.fake.stops_sent())
    assert h.fake.stops_sent()[-1].reason == 'arrived'


def test_shutdown_commands_stop(harness):
    h = harness('/t_planner_shutdown', autostart=True, moves=False)
    assert _wait(lambda: h.fake.moves_sent())
    h.planner.on_shutdown()
    assert _wait(lambda: h.fake.stops_sent())
    assert h.fake.stops_sent()[-1].reason == 'planner shutdown'
    assert not h.planner.active
