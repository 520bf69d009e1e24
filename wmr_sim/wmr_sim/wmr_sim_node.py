"""wmr_sim_node: the simulated base. Executes MotionCommand windows, publishes /clock,
odometry and the ground-truth pose the simulated reader needs.

It follows the contract of a base: a MOVE runs within its duration, then the base stands
still; STOP stops at once; stale, non-finite or out-of-range commands are refused and
counted. And a base never keeps moving for a commander that is gone: ``cmd_motion`` is read
with AUTOMATIC liveliness (``command_lease``), and when the last live writer of it is lost
(a planner killed or hung) the robot stops at once and reports WARN on /diagnostics until a
writer is alive again.
"""

from __future__ import annotations

import math
import sys

from geometry_msgs.msg import PoseStamped, Quaternion
from nav_msgs.msg import Odometry
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from rfid_core.kinematics import Pose2D
from rfid_interfaces.msg import MotionCommand
from rfid_ros.health import Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters
from rfid_ros.qos import liveliness_qos
from wmr_sim.robot import ActuationNoise, RobotLimits, SimRobot

# Simulated time starts here rather than at 0, which ROS tools read as "time not set".
SIM_START = 1.0

PARAMS = (
    Param('rate_hz', 20.0, 'Simulation steps per simulated second.', 1.0, 1000.0),
    Param('real_time_factor', 1.0, 'Simulated seconds per wall-clock second.', 0.01, 1000.0),
    Param('initial_x', 0.0, 'Initial x of the robot in the world frame (m).', -1e4, 1e4),
    Param('initial_y', 0.0, 'Initial y of the robot in the world frame (m).', -1e4, 1e4),
    Param('initial_yaw', 0.0, 'Initial yaw of the robot in the world frame (rad).',
          -math.pi, math.pi),
    Param('max_speed', 0.25, 'Top driving speed (m/s).', 1e-3, 5.0),
    Param('max_turn_rate', 1.0, 'Top turn rate in place (rad/s).', 1e-3, 10.0),
    Param('max_window', 60.0, 'Longest command duration accepted (s).', 0.1, 3600.0),
    Param('max_command_age', 1.0,
          'Commands stamped longer ago than this (s) are ignored as stale.', 0.0, 60.0),
    Param('command_lease', 1.0,
          'Liveliness lease requested on cmd_motion (AUTOMATIC, s of wall clock): a writer is '
          'lost after this long without a sign of life, and the base stops when the last one '
          'is; writers must offer a shorter lease to be heard. 0: liveliness not watched '
          '(any writer is heard).', 0.0, 3600.0, read_only=True),
    Param('distance_scale_stddev', 0.0,
          'Actuation noise: stddev of the per-window distance scale error (fraction).', 0.0, 1.0),
    Param('heading_stddev', 0.0,
          'Actuation noise: stddev of the per-window heading error (rad).', 0.0, 1.0),
    Param('seed', 0, 'Seed of the actuation noise.', 0, 2**31 - 1),
    Param('odom_frame', 'odom', 'Frame of the odometry.'),
    Param('base_frame', 'base_link', 'Frame of the robot base.'),
    Param('world_frame', 'world', 'Frame of the ground truth.'),
)


def _yaw_quaternion(yaw: float) -> Quaternion:
    return Quaternion(z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


class WmrSimNode(Node):
    """A turn-then-drive base in simulated time; the clock source of the whole simulation."""

    def __init__(self, **kwargs) -> None:
        super().__init__('wmr_sim', **kwargs)
        self.params = Parameters(self, PARAMS, on_change=lambda _: self._reset_timer())
        p = self.params
        self.robot = SimRobot(RobotLimits(p['max_speed'], p['max_turn_rate']),
                              ActuationNoise(p['distance_scale_stddev'], p['heading_stddev']),
                              Pose2D(p['initial_x'], p['initial_y'], p['initial_yaw']),
                              seed=p['seed'])
        self.sim_time = SIM_START
        self.health = Health(self, 'base', 'wmr_sim', status=self._status,
                             extra=lambda: {'sim_time': f'{self.sim_time:.2f}',
                                            'moving': self.robot.moving})
        self._clock_pub = self.create_publisher(Clock, '/clock', 10)
        self._odom_pub = self.create_publisher(Odometry, 'odom', 10)
        self._truth_pub = self.create_publisher(PoseStamped, 'ground_truth/pose', 10)
        self.writers_alive = 0
        self._commander_lost = False
        self.create_subscription(
            MotionCommand, 'cmd_motion', self._on_command, liveliness_qos(p['command_lease']),
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness))
        self._timer = None
        self._reset_timer()
        self._publish()

    def _reset_timer(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        dt = 1.0 / self.params['rate_hz']
        self._timer = self.create_timer(dt / self.params['real_time_factor'], self._tick)

    def _status(self) -> tuple[bytes, str]:
        if self._commander_lost:
            return WARN, 'stopped: no live writer of cmd_motion'
        if self.health.counters.get('rejected_commands', 0):
            return WARN, 'rejected commands (see last_problem)'
        return OK, 'moving' if self.robot.moving else 'standing still'

    def _stamp(self):
        return Time(nanoseconds=int(round(self.sim_time * 1e9))).to_msg()

    def _on_liveliness(self, info) -> None:
        """Liveliness of the cmd_motion writers changed: stop when the last one is lost."""
        self.writers_alive = info.alive_count
        if info.alive_count == 0 and info.alive_count_change < 0:
            self.robot.stop()
            self._commander_lost = True
            self.health.problem('commanders_lost',
                                'last live writer of cmd_motion lost: robot stopped')
        elif info.alive_count > 0:
            if self._commander_lost:
                self.get_logger().info('a live writer of cmd_motion is back')
            self._commander_lost = False

    def _on_command(self, msg: MotionCommand) -> None:
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if msg.mode == MotionCommand.STOP:
            self.robot.stop()
            self.health.count('stop_commands')
            return
        if msg.mode != MotionCommand.MOVE:
            self.health.problem('rejected_commands', f'unknown command mode {msg.mode}')
            return
        age = self.sim_time - stamp
        if age > self.params['max_command_age']:
            self.health.problem('rejected_commands', f'stale command ({age:.2f} s old)')
            return
        if not (math.isfinite(msg.duration) and 0.0 < msg.duration <= self.params['max_window']):
            self.health.problem('rejected_commands', f'command duration {msg.duration} refused')
            return
        try:
            self.robot.command(msg.heading, msg.distance, msg.duration, self.sim_time)
        except ValueError as err:
            # An unsafe command is never executed, and does not cancel a safe stop.
            self.health.problem('rejected_commands', f'command refused: {err}')
            return
        self.health.count('move_commands')

    def _tick(self) -> None:
        dt = 1.0 / self.params['rate_hz']
        self.sim_time += dt
        self.robot.step(self.sim_time, dt)
        self._publish()

    def _publish(self) -> None:
        stamp = self._stamp()
        self._clock_pub.publish(Clock(clock=stamp))
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = self.params['odom_frame']
        odom.child_frame_id = self.params['base_frame']
        pose = self.robot.odom_pose
        odom.pose.pose.position.x = pose.x
        odom.pose.pose.position.y = pose.y
        odom.pose.pose.orientation = _yaw_quaternion(pose.yaw)
        odom.twist.twist.linear.x = self.robot.linear_velocity
        odom.twist.twist.angular.z = self.robot.angular_velocity
        self._odom_pub.publish(odom)
        truth = PoseStamped()
        truth.header.stamp = stamp
        truth.header.frame_id = self.params['world_frame']
        t = self.robot.true_pose
        truth.pose.position.x = t.x
        truth.pose.position.y = t.y
        truth.pose.orientation = _yaw_quaternion(t.yaw)
        self._truth_pub.publish(truth)


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run wmr_sim wmr_sim_node`."""
    return run_node(WmrSimNode, 'wmr_sim_node', args)


if __name__ == '__main__':
    sys.exit(main())
