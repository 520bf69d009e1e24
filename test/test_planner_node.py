"""planner_node against a fake localizer: the approach_tag action, search, plan, bad input.

The fake localizer publishes a TargetEstimate every 50 ms, stamped with its clock's now (the
planner then accepts the first one whose scan started after its last window ended), and moves
the tag relative to the robot as each MOVE command says.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import math

from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Path
import pytest
from rclpy.duration import Duration
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import LivelinessPolicy, QoSProfile
from rosgraph_msgs.msg import Clock

from rfid_core.kinematics import relative_after
from rfid_interfaces.action import ApproachTag
from rfid_interfaces.msg import MotionCommand, TargetEstimate
from rfid_mpc_planner.planner_node import PlannerNode
from rfid_mpc_planner.search import SearchConfig
from rfid_ros.qos import liveliness_qos
from rfid_ros.testing import (
    stop_spinning,
    ThreadSafeActionClient,
    wait_until,
    wait_while_spinning,
)

TIMEOUT = 20.0


class FakeLocalizer(Node):
    """Publishes the tag's true (range, bearing); the robot does exactly what it is told."""

    def __init__(self, context, namespace: str, r: float, b: float, found: bool = True,
                 moves: bool = True, qos=None, period: float = 0.05, **node_kwargs) -> None:
        super().__init__('fake_localizer', context=context, namespace=namespace,
                         **node_kwargs)
        self.r, self.b, self.found, self.moves = r, b, found, moves
        self.override: TargetEstimate | None = None
        self.lower = math.nan  # range_lower of the estimates (NaN: no bound)
        self.enabled = True
        self.commands: list[MotionCommand] = []
        self.paths: list[Path] = []
        self.published = 0
        # The planner requests liveliness on the estimates: a writer must offer it.
        self._pub = self.create_publisher(TargetEstimate, 'rfid/estimate',
                                          qos or liveliness_qos(0.2))
        self.diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(MotionCommand, 'cmd_motion', self._on_command, 10)
        self.create_subscription(Path, 'rfid/plan', self.paths.append, 10)
        self.client = ThreadSafeActionClient(self, ApproachTag, 'approach_tag')
        self.create_timer(period, self._tick)

    def _on_command(self, msg: MotionCommand) -> None:
        if msg.mode == MotionCommand.MOVE and self.moves:
            r, b = relative_after(self.r, self.b, msg.heading, msg.distance)
            self.r, self.b = float(r), float(b)
        self.commands.append(msg)

    def _tick(self) -> None:
        if not self.enabled:
            return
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
            msg.range_lower = self.lower
        self._pub.publish(msg)
        self.published += 1

    def moves_sent(self) -> list[MotionCommand]:
        return [c for c in list(self.commands) if c.mode == MotionCommand.MOVE]

    def stops_sent(self) -> list[MotionCommand]:
        return [c for c in list(self.commands) if c.mode == MotionCommand.STOP]


def _wait(condition: Callable[[], bool], timeout: float = TIMEOUT) -> bool:
    """Wait (wall clock, bounded) for ``condition`` while the rig's executor spins."""
    return wait_until(condition, timeout)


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
        stop_spinning(self.executor)
        self.planner.destroy_node()
        self.fake.client.destroy()
        self.fake.destroy_node()


def _factory(cls, context) -> Iterator[Callable[..., object]]:
    """A maker of ``cls(context, ...)`` rigs, all closed at the end of the test."""
    made: list = []

    def make(*args, **kwargs):
        made.append(cls(context, *args, **kwargs))
        return made[-1]

    yield make
    for h in made:
        h.close()


@pytest.fixture
def harness(context, fast_thread_switching) -> Iterator[Callable[..., Harness]]:
    yield from _factory(Harness, context)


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
    # Frame ids follow the namespace, as topics do.
    assert path.header.frame_id == 't_planner_path/base_link'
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
    # Look back, one leg where the robot faced when the search began (a half turn back),
    # look back where it ended: then the search gives up.
    assert [m.distance for m in moves] == pytest.approx([0.0, SearchConfig().leg, 0.0])
    assert [abs(m.heading) for m in moves] == pytest.approx([math.pi] * 3)
    assert result.windows == 3
    assert _wait(lambda: h.fake.stops_sent())
    assert h.fake.stops_sent()[-1].reason == 'tag not found'
    assert h.planner.health.counters['not_found'] == 3


@pytest.mark.parametrize('case, field, value', [
    ('nan_range', 'range', math.nan), ('inf_bearing', 'bearing', math.inf),
    ('nan_stddev', 'range_stddev', math.nan), ('negative_range', 'range', -1.0),
    ('inf_lower', 'range_lower', math.inf), ('negative_lower', 'range_lower', -0.5),
    ('lower_beyond_range', 'range_lower', 3.0)])
def test_a_bad_estimate_is_ignored_and_counted(harness, case, field, value):
    h = harness(f'/t_planner_bad_{case}', autostart=True)
    bad = TargetEstimate(found=True, range=2.0, bearing=0.0, range_lower=math.nan)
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


def test_no_window_drives_past_the_estimates_lower_range_bound(harness):
    h = harness('/t_planner_lower', autostart=True)
    h.fake.moves = False  # the estimate stays put: every window is planned from it
    h.fake.lower = 0.5
    assert _wait(lambda: len(h.fake.moves_sent()) >= 2)
    min_distance = h.planner.params['min_distance']
    assert all(m.distance <= 0.5 - min_distance + 1e-9 for m in h.fake.moves_sent())
    assert any(m.distance > 0.0 for m in h.fake.moves_sent())


def test_shutdown_commands_stop(harness):
    h = harness('/t_planner_shutdown', autostart=True, moves=False)
    assert _wait(lambda: h.fake.moves_sent())
    h.planner.on_shutdown()
    assert _wait(lambda: h.fake.stops_sent())
    assert h.fake.stops_sent()[-1].reason == 'planner shutdown'
    assert not h.planner.active


# --- faults, on simulated time ---------------------------------------------------------------

class SimClock(Node):
    """Publishes simulated time: ``step`` s of it every 20 ms of wall clock."""

    def __init__(self, context, namespace: str, step: float = 0.1, **node_kwargs) -> None:
        super().__init__('sim_clock', context=context, namespace=namespace, **node_kwargs)
        self.time = 1.0
        self.step = step
        self._pub = self.create_publisher(Clock, '/clock', 10)
        self.create_timer(0.02, self._tick)

    def _tick(self) -> None:
        self.time += self.step
        sec = int(self.time)
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = sec, int(round((self.time - sec) * 1e9))
        self._pub.publish(msg)


class SimHarness:
    """Planner (autostart), fake localizer and clock on simulated time; /clock remapped into
    the test's namespace so parallel tests keep their own time. The watched status is named
    relative to the namespace, and reported by its full name, as a localizer in it would."""

    def __init__(self, context, namespace: str, qos=None, **params) -> None:
        remap = {'cli_args': ['--ros-args', '-r', f'/clock:={namespace}/clock']}
        values = dict(use_sim_time=True, window=1.0, estimate_timeout=3.0, autostart=True,
                      fault_statuses=['rfid_localizer: localizer'])
        values.update(params)
        self.status_name = values['fault_statuses'][0]
        self.reported_name = f'{namespace[1:]}/{self.status_name}'
        self.clock = SimClock(context, namespace, **remap)
        self.planner = PlannerNode(context=context, namespace=namespace, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()], **remap)
        # A tag far away and a robot that does not move: the approach never ends by itself.
        self.fake = FakeLocalizer(context, namespace, 50.0, 0.3, moves=False, qos=qos,
                                  period=0.2, parameter_overrides=[
                                      Parameter('use_sim_time', value=True)], **remap)
        self.executor = MultiThreadedExecutor(num_threads=4, context=context)
        for n in (self.clock, self.planner, self.fake):
            self.executor.add_node(n)
        wait_while_spinning(self.executor, lambda: True, 0.0)

    def last(self) -> MotionCommand | None:
        return self.fake.commands[-1] if self.fake.commands else None

    def moving_again_after(self, n: int) -> bool:
        return any(c.mode == MotionCommand.MOVE for c in list(self.fake.commands)[n:])

    def report(self, level: bytes) -> None:
        self.fake.diagnostics.publish(DiagnosticArray(status=[DiagnosticStatus(
            level=level, name=self.reported_name, message='test fault')]))

    def close(self) -> None:
        stop_spinning(self.executor)
        for n in (self.planner, self.fake, self.clock):
            n.destroy_node()


@pytest.fixture
def sim_harness(context, fast_thread_switching) -> Iterator[Callable[..., SimHarness]]:
    yield from _factory(SimHarness, context)


def _held(h: SimHarness, words: str) -> bool:
    last = h.last()
    return (last is not None and last.mode == MotionCommand.STOP
            and last.reason.startswith('hold: ') and words in last.reason)


def test_no_estimate_for_longer_than_the_timeout_stops_holds_and_resumes(sim_harness):
    h = sim_harness('/t_planner_stale')
    assert _wait(lambda: len(h.fake.moves_sent()) >= 2)
    h.fake.enabled = False
    assert _wait(lambda: _held(h, 'no estimate for'))
    stop = h.last()
    # Stopped by the timer of the node's (simulated) clock, after the timeout.
    t_stop = stop.header.stamp.sec + stop.header.stamp.nanosec * 1e-9
    assert t_stop > h.clock.time - 5.0
    assert h.planner.active and h.planner.core.watchdog.holding
    assert h.planner.health.counters['holds'] == 1
    n = len(h.fake.commands)
    h.fake.enabled = True
    assert _wait(lambda: h.moving_again_after(n))
    resumed = [c for c in h.fake.commands[n:] if c.mode == MotionCommand.MOVE][0]
    # Planned from a scan that started after the STOP.
    assert resumed.scan_id >= 0 and h.planner.health.counters['resumes'] == 1
    assert not h.planner.core.watchdog.holding and h.planner.active


def test_a_lost_estimate_publisher_stops_and_holds_until_it_is_back(sim_harness):
    # The fake asserts its liveliness only by publishing: silence is a hung localizer.
    qos = QoSProfile(depth=10, liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
                     liveliness_lease_duration=Duration(seconds=0.1))
    h = sim_harness('/t_planner_writer', qos=qos, estimate_timeout=1000.0,
                    estimate_lease=0.3)
    assert _wait(lambda: len(h.fake.moves_sent()) >= 2)
    h.fake.enabled = False
    assert _wait(lambda: _held(h, 'estimate publisher lost'))
    assert h.planner.health.counters['estimate_writers_lost'] == 1
    assert h.planner.active
    n = len(h.fake.commands)
    h.fake.enabled = True
    assert _wait(lambda: h.moving_again_after(n))
    assert not h.planner.core.watchdog.holding


def test_an_error_status_of_a_watched_node_stops_and_holds_until_it_clears(sim_harness):
    h = sim_harness('/t_planner_diag')
    assert _wait(lambda: len(h.fake.moves_sent()) >= 2)
    h.report(DiagnosticStatus.WARN)
    h.report(DiagnosticStatus.ERROR)
    assert _wait(lambda: _held(h, 'reports ERROR'))
    assert h.status_name in h.last().reason
    n = len(h.fake.commands)
    # Estimates keep coming, the status stays ERROR: nothing moves.
    published = h.fake.published
    assert _wait(lambda: h.fake.published > published + 10)
    assert not h.moving_again_after(n)
    assert h.planner.health.counters['estimates_while_holding'] > 0
    h.report(DiagnosticStatus.OK)
    assert _wait(lambda: h.moving_again_after(n))


def test_an_unwatched_error_status_changes_nothing(sim_harness):
    h = sim_harness('/t_planner_diag_other')
    assert _wait(lambda: len(h.fake.moves_sent()) >= 1)
    h.fake.diagnostics.publish(DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.ERROR, name='someone else: localizer', message='x')]))
    n = len(h.fake.moves_sent())
    assert _wait(lambda: len(h.fake.moves_sent()) >= n + 2)
    assert not h.fake.stops_sent()


def test_the_same_node_of_another_robot_at_error_changes_nothing(sim_harness):
    """fault_statuses watch this robot's nodes: another namespace's localizer is not ours."""
    h = sim_harness('/t_planner_diag_robot')
    assert _wait(lambda: len(h.fake.moves_sent()) >= 1)
    h.fake.diagnostics.publish(DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.ERROR, name=f'other_robot/{h.status_name}', message='x')]))
    n = len(h.fake.moves_sent())
    assert _wait(lambda: len(h.fake.moves_sent()) >= n + 2)
    assert not h.fake.stops_sent()
    h.report(DiagnosticStatus.ERROR)
    assert _wait(lambda: _held(h, 'reports ERROR'))


def test_a_hold_longer_than_the_fault_budget_aborts_the_goal(sim_harness):
    h = sim_harness('/t_planner_budget', autostart=False, fault_budget=2.0)
    handle = h.fake.client.send_goal_async(ApproachTag.Goal(epc='E200'))
    assert _wait(handle.done) and handle.result().accepted
    assert _wait(lambda: len(h.fake.moves_sent()) >= 1)
    h.report(DiagnosticStatus.ERROR)
    result = handle.result().get_result_async()
    assert _wait(result.done)
    assert result.result().status == GoalStatus.STATUS_ABORTED
    reason = result.result().result.reason
    assert 'fault_budget' in reason and 'reports ERROR' in reason
    assert _wait(lambda: h.last().mode == MotionCommand.STOP and 'fault_budget' in h.last().reason)
    assert not h.planner.active and h.planner.health.counters['fault_aborts'] == 1


def test_an_exception_in_a_callback_ends_in_a_stop(sim_harness):
    h = sim_harness('/t_planner_raise')
    assert _wait(lambda: len(h.fake.moves_sent()) >= 1)

    def broken(*_args, **_kwargs):
        raise RuntimeError('broken solver')

    h.planner.core.decide = broken
    assert _wait(lambda: h.last().mode == MotionCommand.STOP
                 and 'broken solver' in h.last().reason)
    assert h.last().reason.startswith('approach failed: planner error in _on_estimate')
    assert not h.planner.active
    assert h.planner.health.counters['callback_errors'] == 1
    # The node lives on: its diagnostics still say what happened.
    assert 'broken solver' in h.planner.health.last_problem


def test_an_empty_fault_status_list_watches_nothing_and_the_approach_runs(context):
    """`fault_statuses:=[]` arrives unset: it means "watch none", never a TypeError."""
    ns = '/t_planner_nowatch'
    planner = PlannerNode(context=context, namespace=ns, cli_args=[
        '--ros-args', '-p', 'fault_statuses:=[]', '-p', 'window:=0.2'])
    fake = FakeLocalizer(context, ns, 20.0, 0.3, moves=False)
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    for n in (planner, fake):
        executor.add_node(n)
    try:
        assert planner.core.settings.gate.fault_statuses == ()
        wait_while_spinning(executor, lambda: len(fake.moves_sent()) >= 1, TIMEOUT)
        for _ in range(3):
            fake.diagnostics.publish(DiagnosticArray(status=[DiagnosticStatus(
                level=DiagnosticStatus.ERROR, name='rfid_localizer: localizer',
                message='down')]))
        n = len(fake.moves_sent())
        assert _wait(lambda: len(fake.moves_sent()) >= n + 3)
        assert not planner.core.holding
        assert planner.health.counters['callback_errors'] == 0
        assert all(c.outcome == MotionCommand.OUTCOME_NONE for c in fake.moves_sent())
    finally:
        stop_spinning(executor)
        planner.destroy_node()
        fake.client.destroy()
        fake.destroy_node()


class CommandListener(Node):
    """Requests a liveliness lease on cmd_motion, as the base does, and counts live writers."""

    def __init__(self, context, namespace: str, lease: float) -> None:
        super().__init__('listener', context=context, namespace=namespace)
        from rclpy.event_handler import SubscriptionEventCallbacks
        self.alive = 0
        self.lost = 0
        events = SubscriptionEventCallbacks(liveliness=self._on_liveliness)
        self.create_subscription(MotionCommand, 'cmd_motion', lambda _m: None,
                                 liveliness_qos(lease), event_callbacks=events)

    def _on_liveliness(self, info) -> None:
        self.alive = info.alive_count
        if info.alive_count_change < 0:
            self.lost += 1


def test_a_hung_planner_loses_its_liveliness_on_the_commands(context):
    """The planner's executor stops (its Python hangs) while the process and DDS live on:
    the commands' MANUAL_BY_TOPIC liveliness, asserted by the node's own timer, lapses."""
    ns = '/t_planner_hung'
    planner = PlannerNode(context=context, namespace=ns, parameter_overrides=[
        Parameter('liveliness_lease', value=0.5), Parameter('autostart', value=False)])
    listener = CommandListener(context, ns, lease=1.0)
    hung = SingleThreadedExecutor(context=context)
    hung.add_node(planner)
    watching = SingleThreadedExecutor(context=context)
    watching.add_node(listener)
    try:
        wait_while_spinning(hung, lambda: True, 0.0)
        assert wait_while_spinning(watching, lambda: listener.alive == 1, TIMEOUT)
        stop_spinning(hung)   # the planner's callbacks run no more; its node lives
        assert _wait(lambda: listener.alive == 0 and listener.lost >= 1)
    finally:
        stop_spinning(watching)
        planner.destroy_node()
        listener.destroy_node()
