"""wmr_sim_node stops when its commander is gone: liveliness of cmd_motion, in one process.

The base runs on its own simulated time (it is the clock); commanders are test nodes whose
writers offer liveliness. A writer with MANUAL_BY_TOPIC liveliness asserts it only by
publishing, so falling silent is what a hung or killed planner looks like to the base.
"""

from __future__ import annotations

import math
import threading
import time

from conftest import stop_spinning, wait_while_spinning
import pytest
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import LivelinessPolicy, QoSProfile
from rclpy.time import Time

from rfid_interfaces.msg import MotionCommand
from rfid_ros.health import OK, WARN
from wmr_sim.wmr_sim_node import WmrSimNode

TIMEOUT = 20.0


def _wait(condition, timeout: float = TIMEOUT) -> bool:
    """Wait (wall clock, bounded) for ``condition`` while the rig's executor spins."""
    done = threading.Event()
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        done.wait(0.02)
    return condition()


def _qos(policy: LivelinessPolicy, lease: float) -> QoSProfile:
    return QoSProfile(depth=10, liveliness=policy,
                      liveliness_lease_duration=Duration(seconds=lease))


class Rig:
    def __init__(self, context, namespace: str) -> None:
        self.sim = WmrSimNode(context=context, namespace=namespace, parameter_overrides=[
            Parameter('real_time_factor', value=5.0), Parameter('command_lease', value=0.3)])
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

    def move(self, pub, distance: float = 4.0) -> None:
        cmd = MotionCommand(mode=MotionCommand.MOVE, heading=0.0, distance=distance,
                            duration=30.0)
        cmd.header.stamp = Time(nanoseconds=int(self.sim.sim_time * 1e9)).to_msg()
        pub.publish(cmd)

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

    def make(namespace: str) -> Rig:
        made.append(Rig(context, namespace))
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
    assert stopped_at < 3.0, 'the 4 m window ran on without its commander'
    assert r.sim._status() == (WARN, 'stopped: no live writer of cmd_motion')
    # The base stays where it stopped.
    t = r.sim.sim_time
    assert _wait(lambda: r.sim.sim_time > t + 2.0)
    assert r.travelled() == pytest.approx(stopped_at)
    # A new live writer commands again, and the base obeys.
    fresh = r.writer(_qos(LivelinessPolicy.AUTOMATIC, 0.1))
    r.move(fresh, distance=0.5)
    assert _wait(lambda: r.travelled() > stopped_at + 0.05)
    assert r.sim.writers_alive >= 1 and r.sim._status()[0] == OK
    assert r.sim.health.counters['move_commands'] == 2


def test_a_writer_that_goes_away_stops_the_base(rig):
    r = rig('/t_wmr_gone_writer')
    pub = r.writer(_qos(LivelinessPolicy.AUTOMATIC, 0.1))
    r.move(pub)
    assert _wait(lambda: r.sim.robot.moving)
    r.peer.destroy_publisher(pub)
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
    assert r.sim.writers_alive == 0
    assert r.sim.health.counters['move_commands'] == 0
