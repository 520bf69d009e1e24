"""wmr_sim_node: the simulated base, a differential-drive robot like one in Gazebo.

It takes velocity commands on ``cmd_vel`` (``geometry_msgs/Twist``, or ``TwistStamped`` with
``twist_stamped: true``), drops a command older than ``cmd_timeout`` (0.5 s, as
diff_drive_controller), limits wheel speeds and accelerations, and publishes ``/clock``,
odometry on ``odom``, the ground-truth pose on ``ground_truth/pose`` and TF on ``/tf``
(``odom -> base_link`` from odometry, ``world -> odom`` so that ``world -> base_link`` is the
truth). Wheel slip and odometry noise are parameters (:mod:`wmr_sim.diff_drive` models
them). It executes no MotionCommand: ``motion_executor`` does, on this base as on a real one.
"""

from __future__ import annotations

from dataclasses import replace
import math
import sys

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from tf2_msgs.msg import TFMessage

from rfid_core.kinematics import Pose2D
from rfid_core.names import resolve_frame
from rfid_ros import convert
from rfid_ros.health import Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters
from rfid_ros.settings_params import build, params_of
from wmr_sim.diff_drive import DiffDriveBase, DriveLimits, DriveNoise, world_from_odom

# Simulated time starts here rather than at 0, which ROS tools read as "time not set".
SIM_START = 1.0

PARAMS = (
    Param('rate_hz', 20.0, 'Simulation steps per simulated second.', 1.0, 1000.0),
    Param('real_time_factor', 1.0, 'Simulated seconds per wall-clock second.', 0.01, 1000.0),
    Param('initial_x', 0.0, 'Initial x of the robot in the world frame (m).', -1e4, 1e4),
    Param('initial_y', 0.0, 'Initial y of the robot in the world frame (m).', -1e4, 1e4),
    Param('initial_yaw', 0.0, 'Initial yaw of the robot in the world frame (rad).',
          -math.pi, math.pi),
    *params_of(DriveLimits, exclude=('cmd_timeout',)),
    Param('cmd_timeout', 0.5,
          'A velocity command older than this is dropped and the base stops (s of wall clock, '
          'as diff_drive_controller; on the simulated clock real_time_factor times as long).',
          0.01, 60.0),
    Param('twist_stamped', False,
          'cmd_vel is geometry_msgs/TwistStamped (else Twist).', read_only=True),
    *params_of(DriveNoise),
    Param('seed', 0, 'Seed of the slip and odometry noise.', 0, 2**31 - 1),
    Param('publish_tf', True, 'Publish odom -> base_link and world -> odom on /tf.'),
    Param('odom_frame', 'odom', 'Frame of the odometry; relative to the '
          'namespace unless it starts with /.'),
    Param('base_frame', 'base_link', 'Frame of the robot base; relative to the '
          'namespace unless it starts with /.'),
    Param('world_frame', 'world', 'Frame of the ground truth; relative to the '
          'namespace unless it starts with /.'),
)


def _limits(values) -> DriveLimits:
    # The timeout is wall-clock (what a commander's silence means): at a real-time factor
    # k it is k times as long on the simulated clock the base steps on.
    return replace(build(DriveLimits, values, exclude=('cmd_timeout',)),
                   cmd_timeout=values['cmd_timeout'] * values['real_time_factor'])


def _noise(values) -> DriveNoise:
    return build(DriveNoise, values)


def _check(values) -> str | None:
    try:
        _limits(values)
        _noise(values)
    except ValueError as err:
        return str(err)
    return None


class WmrSimNode(Node):
    """A differential-drive base in simulated time; the clock source of the simulation."""

    def __init__(self, **kwargs) -> None:
        super().__init__('wmr_sim', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=_check, on_change=self._on_params)
        p = self.params
        self.robot = DiffDriveBase(_limits(p.values), _noise(p.values),
                                   Pose2D(p['initial_x'], p['initial_y'], p['initial_yaw']),
                                   seed=p['seed'])
        self.sim_time = SIM_START
        self.health = Health(self, 'base', self._hardware_id, status=self._status,
                             now=lambda: self.sim_time,
                             extra=lambda: {'sim_time': f'{self.sim_time:.2f}',
                                            'moving': self.robot.moving,
                                            'cmd_timeouts': self.robot.timeouts})
        self._clock_pub = self.create_publisher(Clock, '/clock', 10)
        self._odom_pub = self.create_publisher(Odometry, 'odom', 10)
        self._truth_pub = self.create_publisher(PoseStamped, 'ground_truth/pose', 10)
        self._tf_pub = self.create_publisher(TFMessage, '/tf', 100)
        if p['twist_stamped']:
            self.create_subscription(TwistStamped, 'cmd_vel',
                                     lambda m: self._on_twist(m.twist), 10)
        else:
            self.create_subscription(Twist, 'cmd_vel', self._on_twist, 10)
        self._timer = None
        self._reset_timer()
        self._publish()

    def _on_params(self, values) -> None:
        self.robot.limits = _limits(values)
        self.robot.noise = _noise(values)
        self._reset_timer()

    def _reset_timer(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        dt = 1.0 / self.params['rate_hz']
        self._timer = self.create_timer(dt / self.params['real_time_factor'], self._tick)

    def _hardware_id(self) -> str:
        p = self.params
        return (f'simulated diff-drive base (wheels {p["max_wheel_speed"]:g} m/s, '
                f'{p["wheel_separation"]:g} m apart, {p["rate_hz"]:g} Hz, seed {p["seed"]})')

    def _status(self) -> tuple[bytes, str]:
        if self.health.counters['rejected_commands']:
            return WARN, 'rejected commands (see last_problem)'
        return OK, 'moving' if self.robot.moving else 'standing still'

    def _on_twist(self, twist: Twist) -> None:
        reason = self.robot.cmd_vel(twist.linear.x, twist.angular.z, self.sim_time)
        if reason:
            self.health.problem('rejected_commands', reason)
        else:
            self.health.count('velocity_commands')

    def _tick(self) -> None:
        dt = 1.0 / self.params['rate_hz']
        self.sim_time += dt
        self.robot.step(self.sim_time, dt)
        self._publish()

    def _frame(self, name: str) -> str:
        # Relative frame ids follow the namespace: robot1/odom under /robot1.
        return resolve_frame(self.params[name], self.get_namespace())

    def _publish(self) -> None:
        p = self.params
        stamp = convert.stamp(self.sim_time)
        self._clock_pub.publish(Clock(clock=stamp))
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = self._frame('odom_frame')
        odom.child_frame_id = self._frame('base_frame')
        odom.pose.pose = convert.pose(self.robot.odom_pose)
        odom.twist.twist.linear.x = self.robot.linear_velocity
        odom.twist.twist.angular.z = self.robot.angular_velocity
        self._odom_pub.publish(odom)
        truth = PoseStamped()
        truth.header.stamp = stamp
        truth.header.frame_id = self._frame('world_frame')
        truth.pose = convert.pose(self.robot.true_pose)
        self._truth_pub.publish(truth)
        if p['publish_tf']:
            world_odom = world_from_odom(self.robot.true_pose, self.robot.odom_pose)
            world, odom_frame = self._frame('world_frame'), self._frame('odom_frame')
            self._tf_pub.publish(TFMessage(transforms=[
                convert.transform(world, odom_frame, world_odom, stamp),
                convert.transform(odom_frame, self._frame('base_frame'), self.robot.odom_pose,
                                  stamp)]))


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run wmr_sim wmr_sim_node`."""
    return run_node(WmrSimNode, 'wmr_sim_node', args)


if __name__ == '__main__':
    sys.exit(main())
