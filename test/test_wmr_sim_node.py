"""wmr_sim_node through DDS, in one process: a differential-drive base on cmd_vel (Twist, or
TwistStamped by parameter) that stops by itself when commands stop coming, refuses
non-finite commands, and publishes odometry (heard best effort), the truth and TF."""

from __future__ import annotations

from collections.abc import Callable
import math

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from tf2_msgs.msg import TFMessage

from rfid_core.kinematics import Pose2D
from rfid_core.names import resolve_frame
from rfid_ros import convert
from rfid_ros.qos import odom_qos
from rfid_ros.testing import stop_spinning, wait_until, wait_while_spinning
from wmr_sim.wmr_sim_node import WmrSimNode

TIMEOUT = 20.0


def _wait(condition: Callable[[], bool], timeout: float = TIMEOUT) -> bool:
    return wait_until(condition, timeout)


class Rig:
    def __init__(self, context, namespace: str, **params) -> None:
        overrides = {'real_time_factor': 5.0, **params}
        self.sim = WmrSimNode(context=context, namespace=namespace, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides.items()])
        self.peer = Node('driver', context=context, namespace=namespace)
        self.odom: list[Odometry] = []
        self.tf: list[TFMessage] = []
        self.peer.create_subscription(Odometry, 'odom', self.odom.append, odom_qos())
        self.peer.create_subscription(TFMessage, '/tf', self.tf.append, 100)
        stamped = params.get('twist_stamped', False)
        self.pub = self.peer.create_publisher(TwistStamped if stamped else Twist, 'cmd_vel', 10)
        self.stamped = stamped
        self.executor = MultiThreadedExecutor(num_threads=2, context=context)
        self.executor.add_node(self.sim)
        self.executor.add_node(self.peer)
        wait_while_spinning(self.executor, lambda: True, 0.0)
        assert _wait(lambda: self.pub.get_subscription_count() >= 1)

    def send(self, v: float, w: float) -> None:
        twist = Twist()
        twist.linear.x, twist.angular.z = v, w
        self.pub.publish(TwistStamped(twist=twist) if self.stamped else twist)

    def close(self) -> None:
        stop_spinning(self.executor)
        self.sim.destroy_node()
        self.peer.destroy_node()


@pytest.fixture
def rig(context, fast_thread_switching):
    made = []

    def make(namespace: str, **params) -> Rig:
        made.append(Rig(context, namespace, **params))
        return made[-1]

    yield make
    for r in made:
        r.close()


@pytest.mark.parametrize('stamped', [False, True], ids=['Twist', 'TwistStamped'])
def test_velocity_commands_drive_the_base_and_odometry_follows(rig, stamped):
    r = rig(f'/t_wmr_drive_{int(stamped)}', twist_stamped=stamped)
    # Commands every 0.1 s of wall clock (0.5 s of sim time, within the 2.5 s timeout).
    for _ in range(20):
        r.send(0.2, 0.0)
        wait_until(lambda: False, 0.1)
    # every command taken (the node's thread may still be on the last ones on a busy machine)
    assert _wait(lambda: r.sim.health.counters['velocity_commands'] >= 20)
    assert r.sim.robot.true_pose.x > 0.5
    last = r.odom[-1]
    # the frames follow the node's namespace
    ns = r.sim.get_namespace()
    assert last.header.frame_id == resolve_frame('odom', ns) == f'{ns[1:]}/odom'
    assert last.child_frame_id == resolve_frame('base_link', ns)
    assert last.pose.pose.position.x > 0.5


def test_the_base_stops_by_itself_when_commands_stop(rig):
    r = rig('/t_wmr_timeout', cmd_timeout=0.2)
    r.send(0.2, 0.5)
    assert _wait(lambda: r.sim.robot.moving)
    # Timeout 0.2 s of wall clock = 1 s of sim time at 5x: it stops after about that.
    assert _wait(lambda: not r.sim.robot.moving)
    assert r.sim.robot.timeouts == 1
    stopped = r.sim.robot.true_pose
    t = r.sim.sim_time
    assert _wait(lambda: r.sim.sim_time > t + 2.0)
    assert r.sim.robot.true_pose == stopped
    assert 0.1 < stopped.x < 0.5


def test_non_finite_commands_are_refused_and_counted(rig):
    r = rig('/t_wmr_nan')
    r.send(math.nan, 0.0)
    r.send(0.1, math.inf)
    assert _wait(lambda: r.sim.health.counters['rejected_commands'] == 2)
    assert not r.sim.robot.moving and r.sim.robot.true_pose == Pose2D()
    assert 'not finite' in r.sim.health.last_problem


def test_tf_places_the_robot_at_its_true_pose_in_the_world(rig):
    r = rig('/t_wmr_tf', initial_x=1.0, initial_y=-0.5, initial_yaw=0.3)
    for _ in range(10):
        r.send(0.2, 0.3)
        wait_until(lambda: False, 0.1)
    assert _wait(lambda: len(r.tf) > 10)
    # Once the robot stands still, the last transforms and the truth stay put: compare them.
    assert _wait(lambda: not r.sim.robot.moving)
    t = r.sim.sim_time
    assert _wait(lambda: convert.seconds(r.tf[-1].transforms[0].header.stamp) > t + 0.5)
    msg = r.tf[-1]
    frames = {(t.header.frame_id, t.child_frame_id): t.transform for t in msg.transforms}
    world, odom, base = (f't_wmr_tf/{f}' for f in ('world', 'odom', 'base_link'))
    assert set(frames) == {(world, odom), (odom, base)}
    wo, ob = frames[(world, odom)], frames[(odom, base)]
    world_odom = Pose2D(wo.translation.x, wo.translation.y, convert.yaw(wo.rotation))
    x, y = world_odom.to_world(ob.translation.x, ob.translation.y)
    truth = r.sim.robot.true_pose
    assert (x, y) == pytest.approx((truth.x, truth.y), abs=1e-9)
    assert math.remainder(world_odom.yaw + convert.yaw(ob.rotation) - truth.yaw,
                          2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    assert (truth.x, truth.y) != pytest.approx((1.0, -0.5))
