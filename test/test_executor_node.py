"""motion_executor through DDS, in one process, driving wmr_sim_node on cmd_vel: it executes
a window and reports it, stands still when its commander is gone (liveliness of cmd_motion),
also while another writer is alive, refuses commands stamped in the future or longer than
max_window (and says so on motion_result), reports two planners, hears best-effort odometry,
aborts on stale odometry and stands still at shutdown; it sends the type the base takes
(twist_stamped: auto) and fails a window no base takes, obeys safety_stop, follows one
odometry frame and reports a second executor in its namespace.

The base runs on its own simulated time (it is the clock); commanders are test nodes whose
writers offer liveliness. A writer with MANUAL_BY_TOPIC liveliness asserts it only by
publishing, so falling silent is what a hung or killed planner looks like.
"""

from __future__ import annotations

from collections.abc import Callable
import math
from types import SimpleNamespace

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from std_msgs.msg import Bool

from rfid_interfaces.msg import MotionCommand, MotionResult
from rfid_motion import executor_core
from rfid_motion.motion_executor import MotionExecutor, TWIST_STAMPED
from rfid_ros.qos import liveliness_qos
from rfid_ros.testing import private_context, stop_spinning, wait_until, wait_while_spinning
from wmr_sim.wmr_sim_node import WmrSimNode

TIMEOUT = 20.0
# Real time, as on a robot: the executor steers on odometry, and at a factor k a wall-clock
# delay in this busy process (coverage, two cores) is k times as long on the clock it steers
# by (a turn overshoots, odometry goes stale).
RTF = 1.0


def _wait(condition: Callable[[], bool], timeout: float = TIMEOUT) -> bool:
    return wait_until(condition, timeout)


def _qos(policy: LivelinessPolicy, lease: float) -> QoSProfile:
    return QoSProfile(depth=10, liveliness=policy,
                      liveliness_lease_duration=Duration(seconds=lease))


class Rig:
    def __init__(self, context, namespace: str, lease: float = 0.3, stamped: bool = False,
                 sim: bool = True, executor_context=None, **params) -> None:
        self.sim = WmrSimNode(context=context, namespace=namespace, parameter_overrides=[
            Parameter('real_time_factor', value=RTF),
            Parameter('twist_stamped', value=stamped)]) if sim else None
        overrides = {'use_sim_time': sim, 'command_lease': lease, 'twist_stamped': stamped,
                     **(executor_core.on_simulated_clock(RTF) if sim else {}), **params}
        # In a context of its own, the executor is another DDS participant, as another
        # process is (one participant holds a topic with one type only).
        self.ex = MotionExecutor(context=executor_context or context, namespace=namespace,
                                 parameter_overrides=[Parameter(k, value=v)
                                                      for k, v in overrides.items()])
        self.peer = Node('commander', context=context, namespace=namespace)
        self.results: list[MotionResult] = []
        self.cmd_vel: list[Twist] = []
        self.peer.create_subscription(MotionResult, 'motion_result', self.results.append, 10)
        self.peer.create_subscription(
            TwistStamped if stamped else Twist, 'cmd_vel',
            lambda m: self.cmd_vel.append(m.twist if stamped else m), 100)
        self.executor = MultiThreadedExecutor(num_threads=3, context=context)
        self.closed = False
        self.own = None
        for n in self.nodes:
            if n is self.ex and executor_context is not None:
                self.own = MultiThreadedExecutor(num_threads=2, context=executor_context)
                self.own.add_node(n)
            else:
                self.executor.add_node(n)
        wait_while_spinning(self.executor, lambda: True, 0.0)
        if self.own is not None:
            wait_while_spinning(self.own, lambda: True, 0.0)

    @property
    def nodes(self) -> list[Node]:
        return [n for n in (self.sim, self.ex, self.peer) if n is not None]

    def now(self) -> float:
        return self.ex.get_clock().now().nanoseconds * 1e-9

    def writer(self, qos: QoSProfile):
        pub = self.peer.create_publisher(MotionCommand, 'cmd_motion', qos)
        assert _wait(lambda: pub.get_subscription_count() >= 1)
        # Odometry (and with the simulator, its clock) reaches the executor before the test
        # commands: no MOVE is refused for want of it.
        assert _wait(lambda: self.ex.core.odom_fresh(self.now()))
        return pub

    def move(self, pub, distance: float = 4.0, duration: float = 10.0, stamp=None,
             heading: float = 0.0) -> None:
        cmd = MotionCommand(mode=MotionCommand.MOVE, heading=heading, distance=distance,
                            duration=duration, scan_id=42)
        cmd.header.stamp = stamp or Time(nanoseconds=int(self.now() * 1e9)).to_msg()
        pub.publish(cmd)

    def counter(self, name: str) -> int:
        return self.ex.health.counters.get(name, 0)

    def travelled(self) -> float:
        p = self.sim.robot.true_pose
        return math.hypot(p.x, p.y)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        stop_spinning(self.executor)
        if self.own is not None:
            stop_spinning(self.own)
        for n in self.nodes:
            n.destroy_node()


@pytest.fixture
def rig(context, fast_thread_switching):
    made = []

    def make(namespace: str, **kwargs) -> Rig:
        made.append(Rig(context, namespace, **kwargs))
        return made[-1]

    yield make
    for r in made:
        r.close()


@pytest.mark.parametrize('stamped', [False, True], ids=['Twist', 'TwistStamped'])
def test_a_window_is_executed_on_the_base_and_reported(rig, stamped):
    # Liveliness not watched: a lapse in this busy process would pause the window.
    r = rig(f'/t_ex_done_{int(stamped)}', stamped=stamped, lease=0.0)
    pub = r.writer(liveliness_qos(0.0))
    r.move(pub, distance=0.6, heading=0.8, duration=15.0)
    assert _wait(lambda: bool(r.results))
    done = r.results[0]
    assert (done.status, done.reason, done.scan_id) == (MotionResult.STATUS_DONE,
                                                       MotionResult.REASON_NONE, 42)
    # On its mark within a loaded process's precision: the tolerances themselves hold in
    # lockstep (rfid_motion/test/test_executor_core.py); here a tick or an odometry message
    # can come late by a wall-clock delay times the real-time factor.
    assert done.executed_turn == pytest.approx(0.8, abs=0.03)
    assert done.executed_distance == pytest.approx(0.6, abs=0.02)
    assert done.header.frame_id == f'{r.sim.get_namespace()[1:]}/odom'
    assert _wait(lambda: not r.sim.robot.moving)
    p = r.sim.robot.odom_pose
    assert math.hypot(p.x, p.y) == pytest.approx(0.6, abs=0.02)
    assert r.cmd_vel[-1].linear.x == 0.0 and r.cmd_vel[-1].angular.z == 0.0


def test_a_silent_commander_stops_the_robot_and_a_new_one_resumes(rig):
    # The executor's default lease: AUTOMATIC liveliness is asserted by DDS's threads, and a
    # loaded machine may starve them longer than a short lease (a live writer then lapses).
    lease = 1.0
    r = rig('/t_ex_lost_writer', lease=lease)
    hung = r.writer(_qos(LivelinessPolicy.MANUAL_BY_TOPIC, lease))
    r.move(hung, duration=4.0)

    def alive_until_moving() -> bool:
        hung.assert_liveliness()
        return r.travelled() > 0.05

    assert _wait(alive_until_moving)
    silent_at = r.travelled()
    # No more commands and no more liveliness: the last live writer is lost.
    assert _wait(lambda: r.counter('commanders_lost') == 1)
    assert _wait(lambda: not r.sim.robot.moving)
    stopped_at = r.travelled()
    # Within its lease at top speed and a stop (0.25 m + 0.06 m), not the window's 0.9 m.
    assert stopped_at < silent_at + 0.5, 'the window ran on without its commander'
    assert r.ex.core.status(r.now()) == (executor_core.WARN,
                                         'stopped: no live writer of cmd_motion')
    # The robot stays where it stopped, past the end of the window it was given, which is
    # reported as the commander's loss.
    assert _wait(lambda: any(m.reason == MotionResult.REASON_COMMANDER_LOST
                             for m in r.results))
    assert r.travelled() == pytest.approx(stopped_at, abs=0.02)
    # A new live writer commands again, and the robot obeys. Its count is waited for, not read
    # at one instant (its liveliness is asserted by DDS's threads).
    fresh = r.writer(_qos(LivelinessPolicy.AUTOMATIC, lease))
    r.move(fresh, distance=0.5)
    assert _wait(lambda: r.travelled() > stopped_at + 0.05)
    assert _wait(lambda: r.ex.core.writers_alive >= 1)
    assert r.counter('move_commands') == 2


def test_a_writer_without_liveliness_is_not_heard(rig):
    r = rig('/t_ex_no_lease')
    incompatible = []
    r.peer.create_publisher(MotionCommand, 'cmd_motion', 10, event_callbacks=(
        PublisherEventCallbacks(incompatible_qos=incompatible.append)))
    assert _wait(lambda: bool(incompatible))
    assert r.ex.core.writers_alive == 0 and r.counter('move_commands') == 0


def test_commands_stamped_in_the_future_or_too_long_are_refused_and_reported(rig):
    r = rig('/t_ex_future', lease=0.0)
    pub = r.writer(liveliness_qos(0.0))
    r.move(pub, stamp=Time(nanoseconds=int((r.now() + 1e6) * 1e9)).to_msg())
    r.move(pub, stamp=TimeMsg(sec=2**31 - 1, nanosec=0))
    r.move(pub, distance=10.0, duration=40.0)
    assert _wait(lambda: r.counter('rejected_commands') == 3)
    assert _wait(lambda: len(r.results) == 3)
    assert {m.status for m in r.results} == {MotionResult.STATUS_REFUSED}
    assert 'max_window' in r.results[2].message and 'in the future' in r.results[0].message
    t = r.sim.sim_time
    assert _wait(lambda: r.sim.sim_time > t + 1.0)
    assert r.travelled() == 0.0 and r.counter('move_commands') == 0


def test_two_planners_driving_are_an_error_and_the_readers_turns_are_not(rig):
    # Liveliness not watched: a lapse in this busy process would forget the commanders.
    r = rig('/t_ex_two_writers', lease=0.0)
    planner = r.writer(liveliness_qos(0.0))
    reader = r.writer(liveliness_qos(0.0))
    r.move(planner, distance=0.2)
    r.move(reader, distance=0.0, heading=0.3)
    r.move(planner, distance=0.2)
    r.move(reader, distance=0.0, heading=-0.3)
    assert _wait(lambda: r.counter('move_commands') == 4)
    assert r.ex.core.status(r.now())[0] != executor_core.ERROR and r.counter('conflicts') == 0
    second = Node('second_planner', context=r.peer.context, namespace=r.peer.get_namespace())
    try:
        pub = second.create_publisher(MotionCommand, 'cmd_motion', liveliness_qos(0.0))
        assert _wait(lambda: pub.get_subscription_count() >= 1)
        r.move(pub, distance=0.3)
        assert _wait(lambda: r.counter('conflicts') == 1)
        level, message = r.ex.core.status(r.now())
        assert level == executor_core.ERROR and 'two planners' in message
    finally:
        second.destroy_node()


def test_best_effort_odometry_is_heard_and_stale_odometry_aborts_with_zero(rig):
    """No simulator: a best-effort odometry publisher (as many bases have) on wall clock."""
    r = rig('/t_ex_odom', sim=False, lease=0.0)
    odom = r.peer.create_publisher(Odometry, 'odom', QoSProfile(
        depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
    feeding = [True]

    def feed() -> None:
        if feeding[0]:
            msg = Odometry()
            msg.header.frame_id = 'odom'
            # Stamped now: freshness is by the stamp (one stamped 0 is stale).
            msg.header.stamp = r.peer.get_clock().now().to_msg()
            msg.pose.pose.orientation.w = 1.0
            odom.publish(msg)
    r.peer.create_timer(0.02, feed)
    pub = r.writer(liveliness_qos(0.0))
    r.move(pub, distance=1.0, duration=10.0)
    assert _wait(lambda: any(t.linear.x > 0.0 for t in r.cmd_vel))
    feeding[0] = False
    assert _wait(lambda: bool(r.results))
    assert (r.results[0].status, r.results[0].reason) == (MotionResult.STATUS_ABORTED,
                                                          MotionResult.REASON_ODOM_STALE)
    assert _wait(lambda: r.cmd_vel[-1].linear.x == 0.0)
    # At shutdown: zero velocity at once.
    feeding[0] = True
    assert _wait(lambda: r.ex.core.odom_fresh(r.now()))
    r.move(pub, distance=1.0, duration=10.0)
    assert _wait(lambda: r.cmd_vel[-1].linear.x > 0.0)
    r.ex.on_shutdown()
    assert _wait(lambda: r.results[-1].reason == MotionResult.REASON_SHUTDOWN)
    assert _wait(lambda: r.cmd_vel[-1].linear.x == 0.0 and r.cmd_vel[-1].angular.z == 0.0)


def test_auto_sends_the_type_the_base_takes(rig):
    # A TwistStamped-only base (as a Jazzy TurtleBot 4): the graph says so, the window runs.
    r = rig('/t_ex_auto', stamped=True, twist_stamped='auto', lease=0.0)
    pub = r.writer(liveliness_qos(0.0))
    r.move(pub, distance=0.3, duration=10.0)
    assert _wait(lambda: bool(r.results))
    assert r.results[0].status == MotionResult.STATUS_DONE
    assert r.ex._cmd_type == TWIST_STAMPED
    assert r.travelled() > 0.25


def test_a_base_of_another_type_fails_the_window_at_error_and_is_not_driven(rig):
    with private_context() as own:
        r = rig('/t_ex_wrong_type', stamped=True, twist_stamped=False, lease=0.0,
                executor_context=own)
        try:
            _another_type(r)
        finally:
            r.close()


def _another_type(r: Rig) -> None:
    pub = r.writer(liveliness_qos(0.0))
    r.move(pub, distance=1.0, duration=10.0)
    assert _wait(lambda: bool(r.results))
    result = r.results[0]
    assert (result.status, result.reason) == (MotionResult.STATUS_ABORTED,
                                              MotionResult.REASON_NO_BASE)
    assert result.elapsed < r.ex.core.config.follow_timeout + 2.0
    assert 'TwistStamped' in result.message
    assert r.travelled() == 0.0
    level, message = r.ex.core.status(r.now())
    assert level == executor_core.ERROR and 'TwistStamped' in message


def test_a_hung_planner_stops_the_robot_while_the_reader_is_alive(rig):
    # The reader (pointing: base) writes cmd_motion too and stays alive while the planner's
    # writer lapses (SIGSTOP, SIGKILL). In one process a participant's writers lapse
    # together, so the middleware's event for two processes is given to the node as DDS
    # would: one writer alive, one not alive.
    r = rig('/t_ex_hung_planner', lease=0.0)
    planner = r.writer(liveliness_qos(0.0))
    r.move(planner, distance=4.0, duration=4.0)
    assert _wait(lambda: r.travelled() > 0.05)
    lapsed_at = r.travelled()
    r.ex._on_liveliness(SimpleNamespace(alive_count=1, alive_count_change=-1,
                                        not_alive_count=1, not_alive_count_change=1))
    assert r.counter('writers_lapsed') == 1
    assert _wait(lambda: not r.sim.robot.moving)
    stopped_at = r.travelled()
    # A stop at once (0.06 m at top speed), not the window's 0.9 m.
    assert stopped_at < lapsed_at + 0.25, 'the window ran on without its commander'
    assert _wait(lambda: any(m.reason == MotionResult.REASON_COMMANDER_LOST
                             for m in r.results))
    assert r.travelled() == pytest.approx(stopped_at, abs=0.02)


def test_the_safety_input_stops_the_robot_at_once_and_holds_until_released(rig):
    r = rig('/t_ex_safety', lease=0.0)
    pub = r.writer(liveliness_qos(0.0))
    safety = r.peer.create_publisher(Bool, 'safety_stop', 10)
    assert _wait(lambda: safety.get_subscription_count() >= 1)
    r.move(pub, distance=4.0, duration=10.0)
    assert _wait(lambda: r.travelled() > 0.05)
    safety.publish(Bool(data=True))
    assert _wait(lambda: bool(r.results))
    assert (r.results[0].status, r.results[0].reason) == (MotionResult.STATUS_ABORTED,
                                                          MotionResult.REASON_SAFETY_STOP)
    assert _wait(lambda: not r.sim.robot.moving)
    stopped_at = r.travelled()
    assert stopped_at < 1.0
    assert r.ex.core.status(r.now())[0] == executor_core.WARN
    r.move(pub, distance=1.0, duration=10.0)
    assert _wait(lambda: len(r.results) == 2)
    assert r.results[1].status == MotionResult.STATUS_REFUSED
    safety.publish(Bool(data=False))
    assert _wait(lambda: r.ex.core.safety_stop is None)
    r.move(pub, distance=0.2, duration=10.0)
    assert _wait(lambda: r.travelled() > stopped_at + 0.05)


def test_odometry_in_a_second_frame_is_refused_and_counted(rig):
    r = rig('/t_ex_frames', sim=False, lease=0.0)
    odom = r.peer.create_publisher(Odometry, 'odom', 10)
    frames = ['odom', 'odom_ekf']

    def feed() -> None:
        frames.reverse()
        msg = Odometry()
        msg.header.frame_id = frames[0]
        msg.header.stamp = r.peer.get_clock().now().to_msg()
        msg.pose.pose.position.x = 0.0 if frames[0] == 'odom' else 0.55
        msg.pose.pose.orientation.w = 1.0
        odom.publish(msg)
    r.peer.create_timer(0.02, feed)
    assert _wait(lambda: r.counter('wrong_odom_frame') >= 5)
    assert r.ex._odom.frame in frames
    followed = 0.0 if r.ex._odom.frame == 'odom' else 0.55
    assert r.ex.core.pose.x == followed


def test_a_second_executor_in_the_namespace_is_an_error(rig, context):
    r = rig('/t_ex_twin', lease=0.0)
    twin = MotionExecutor(context=context, namespace='/t_ex_twin', parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('command_lease', value=0.0)])
    try:
        r.executor.add_node(twin)
        assert _wait(lambda: r.counter('second_executors') >= 1)
        level, message = r.ex.core.status(r.now())
        assert level == executor_core.ERROR and 'second motion executor' in message
    finally:
        r.executor.remove_node(twin)
        twin.destroy_node()
