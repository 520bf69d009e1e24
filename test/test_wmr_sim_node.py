"""wmr_sim_node through DDS, in one process: it stops when its commander is gone (liveliness
of cmd_motion), refuses commands stamped in the future or longer than max_window, and reports
two planners commanding drives on the same topic.

The base runs on its own simulated time (it is the clock); commanders are test nodes whose
writers offer liveliness. A writer with MANUAL_BY_TOPIC liveliness asserts it only by
publishing, so falling silent is what a hung or killed planner looks like to the base.
"""

from __future__ import annotations

from collections.abc import Callable
import math

from builtin_interfaces.msg import Time as TimeMsg
import pytest
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import LivelinessPolicy, QoSProfile
from rclpy.time import Time

from rfid_interfaces.msg import MotionCommand
from rfid_ros.qos import liveliness_qos
from rfid_ros.testing import stop_spinning, wait_until, wait_while_spinning
from wmr_sim import base_core
from wmr_sim.wmr_sim_node import WmrSimNode

TIMEOUT = 20.0


def _wait(condition: Callable[[], bool], timeout: float = TIMEOUT) -> bool:
    """Wait (wall clock, bounded) for ``condition`` while the rig's executor spins."""
    return wait_until(condition, timeout)


def _qos(policy: LivelinessPolicy, lease: float) -> QoSProfile:
    return QoSProfile(depth=10, liveliness=policy,
                      liveliness_lease_duration=Duration(seconds=lease))


class Rig:
    def __init__(self, context, namespace: str, lease: float = 0.3) -> None:
        self.sim = WmrSimNode(context=context, namespace=namespace, parameter_overrides=[
            Parameter('real_time_factor', value=5.0), Parameter('command_lease', value=lease)])
        self.peer = Node('commander', context=context, namespace=namespace)
        self.executor = MultiThreadedExecutor(num_threads=2, context=context)
        self.executor.add_node(self.sim)
        self.executor.add_node(self.peer)
        wait_while_spinning(self.executor, lambda: True, 0.0)

    def writer(self, qos: QoSProfile):
        pub = self.peer.create_publisher(MotionCommand, 'cmd_motion', qos)
        # Matched; a writer in the same participant counts as alive from its first message.
        assert _wait(lambda: pub.get_subscription_count() >= 1)
        return pub

    def move(self, pub, distance: float = 4.0, duration: float = 10.0,
             stamp=None, heading: float = 0.0) -> None:
        cmd = MotionCommand(mode=MotionCommand.MOVE, heading=heading, distance=distance,
                            duration=duration)
        cmd.header.stamp = stamp or Time(nanoseconds=int(self.sim.sim_time * 1e9)).to_msg()
        pub.publish(cmd)

    def counter(self, name: str) -> int:
        return self.sim.health.counters.get(name, 0)

    def travelled(self) -> float:
        p = self.sim.robot.true_pose
        return math.hypot(p.x, p.y)

    def close(self) -> None:
        stop_spinning(self.executor)
        self.sim.destroy_node()
        self.peer.destroy_node()


@pytest.fixture
def rig(context, fast_thread_switching):
    made = []

    def make(namespace: str, **kwargs) -> Rig:
        made.append(Rig(context, namespace, **kwargs))
        return made[-1]

    yield make
    for r in made:
        r.close()


def test_a_silent_commander_stops_the_base_and_a_new_one_resumes(rig):
    r = rig('/t_wmr_lost_writer')
    hung = r.writer(_qos(LivelinessPolicy.MANUAL_BY_TOPIC, 0.1))
    r.move(hung)
    assert _wait(lambda: r.sim.robot.moving and r.travelled() > 0.05)
    # No more commands and no more liveliness: the last live writer is lost.
    assert _wait(lambda: r.sim.health.counters['commanders_lost'] == 1)
    assert not r.sim.robot.moving
    stopped_at = r.travelled()
    assert stopped_at < 2.4, 'the 4 m window ran on without its commander'
    assert r.sim.core.status() == (base_core.WARN, 'stopped: no live writer of cmd_motion')
    # The base stays where it stopped, past the end of the window it was given.
    end = r.sim.robot.window.end
    assert _wait(lambda: r.sim.sim_time > end + 1.0)
    assert r.travelled() == pytest.approx(stopped_at)
    # A new live writer commands again, and the base obeys.
    fresh = r.writer(_qos(LivelinessPolicy.AUTOMATIC, 0.1))
    r.move(fresh, distance=0.5)
    assert _wait(lambda: r.travelled() > stopped_at + 0.05)
    assert r.sim.core.writers_alive >= 1 and r.sim.core.status()[0] == base_core.OK
    assert r.sim.health.counters['move_commands'] == 2


def test_a_writer_that_goes_away_stops_the_base(rig):
    r = rig('/t_wmr_gone_writer')
    # A node the executor does not spin: destroying its publisher cannot race a wait set.
    leaving = Node('leaving', context=r.peer.context, namespace=r.peer.get_namespace())
    pub = leaving.create_publisher(MotionCommand, 'cmd_motion',
                                   _qos(LivelinessPolicy.AUTOMATIC, 0.1))
    assert _wait(lambda: pub.get_subscription_count() >= 1)
    r.move(pub, distance=4.0, duration=15.0)
    assert _wait(lambda: r.sim.robot.moving)
    leaving.destroy_node()
    assert _wait(lambda: not r.sim.robot.moving)
    assert r.sim.health.counters['commanders_lost'] == 1
    assert r.travelled() < 3.0


def test_a_writer_without_liveliness_is_not_heard(rig):
    """The base requests a lease: a writer that offers none does not match (its commands
    could outlive it), which the writer sees as an incompatible QoS."""
    r = rig('/t_wmr_no_lease')
    incompatible = []
    r.peer.create_publisher(MotionCommand, 'cmd_motion', 10, event_callbacks=(
        PublisherEventCallbacks(incompatible_qos=incompatible.append)))
    assert _wait(lambda: bool(incompatible))
    assert r.sim.core.writers_alive == 0
    assert r.sim.health.counters['move_commands'] == 0


def test_commands_stamped_in_the_future_are_refused(rig):
    """The probe's MOVE stamped 1e6 s ahead, and one at sec = 2^31 - 1, moved the robot."""
    r = rig('/t_wmr_future')
    pub = r.writer(_qos(LivelinessPolicy.AUTOMATIC, 0.1))
    ahead = Time(nanoseconds=int((r.sim.sim_time + 1e6) * 1e9)).to_msg()
    r.move(pub, stamp=ahead)
    r.move(pub, stamp=TimeMsg(sec=2**31 - 1, nanosec=0))
    assert _wait(lambda: r.counter('rejected_commands') == 2)
    t = r.sim.sim_time
    assert _wait(lambda: r.sim.sim_time > t + 1.0)
    assert r.travelled() == 0.0 and r.counter('move_commands') == 0
    assert 'in the future' in r.sim.health.last_problem


def test_a_move_longer_than_max_window_is_refused(rig):
    """The hung commander's one 40 s, 10 m MOVE is refused at the default max_window."""
    r = rig('/t_wmr_long')
    pub = r.writer(_qos(LivelinessPolicy.AUTOMATIC, 0.1))
    r.move(pub, distance=10.0, duration=40.0)
    assert _wait(lambda: r.counter('rejected_commands') == 1)
    assert 'max_window' in r.sim.health.last_problem
    assert not r.sim.robot.moving and r.travelled() == 0.0


def test_two_planners_driving_are_an_error_and_the_readers_turns_are_not(rig):
    # Liveliness not watched: a lapse in this busy process would forget the commanders.
    r = rig('/t_wmr_two_writers', lease=0.0)
    planner = r.writer(liveliness_qos(0.0))
    reader = r.writer(liveliness_qos(0.0))
    # The reader of `pointing: base` shares the topic with heading-only turns.
    r.move(planner, distance=0.2)
    r.move(reader, distance=0.0, heading=0.3)
    r.move(planner, distance=0.2)
    r.move(reader, distance=0.0, heading=-0.3)
    assert _wait(lambda: r.counter('move_commands') == 4)
    assert r.sim.core.status()[0] != base_core.ERROR and r.counter('conflicts') == 0
    second = Node('second_planner', context=r.peer.context, namespace=r.peer.get_namespace())
    try:
        pub = second.create_publisher(MotionCommand, 'cmd_motion', liveliness_qos(0.0))
        assert _wait(lambda: pub.get_subscription_count() >= 1)
        r.move(pub, distance=0.3)
        assert _wait(lambda: r.counter('conflicts') == 1)
        level, message = r.sim.core.status()
        assert level == base_core.ERROR and 'two planners' in message
        assert r.sim.core.commanders == 2
    finally:
        second.destroy_node()
