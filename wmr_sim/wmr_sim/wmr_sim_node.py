"""wmr_sim_node: the simulated base. Executes MotionCommand windows, publishes /clock,
odometry and the ground-truth pose the simulated reader needs.

It follows the contract of a base (:mod:`wmr_sim.base_core` decides): a MOVE runs within its
duration, then the base stands still; STOP stops at once; commands that are stale, stamped
in the future, non-finite, out of range or longer than ``max_window`` are refused and
counted; a window runs from its stamp. A base never keeps moving for a commander that is gone:
``cmd_motion`` is read with AUTOMATIC liveliness (``command_lease``), and when the last live
writer of it is lost (a planner killed or hung) the robot stands still at once and reports
WARN on /diagnostics until a writer is alive again (which lets the window go on, if it is not
over yet). Two writers that both command drives (two planners) are reported as
ERROR on /diagnostics and in the log; the reader's heading-only turns are no such conflict.
"""

from __future__ import annotations

from dataclasses import replace
import math
import sys

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from rfid_core.kinematics import Pose2D
from rfid_core.names import resolve_frame
from rfid_interfaces.msg import MotionCommand
from rfid_ros import convert
from rfid_ros.health import ERROR, Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters
from rfid_ros.qos import liveliness_qos
from wmr_sim import base_core
from wmr_sim.base_core import BaseConfig, BaseCore, Command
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
    Param('max_window', 15.0,
          'Longest command duration accepted (s): no single command drives for longer '
          "without a fresh one (longer than the planner's window, 10 s by default).",
          0.1, 3600.0),
    Param('max_command_age', 1.0,
          'Commands stamped longer ago than this are refused as stale (s of wall clock: the '
          'delay a command may take to arrive; on the simulated clock real_time_factor times '
          'as long). A command whose window is already over is refused whatever its age.',
          0.0, 60.0),
    Param('max_future', 0.5,
          'Commands stamped further ahead than this (s) are refused: clocks of the commanders '
          "never lead the base's by more.", 0.0, 60.0),
    Param('conflict_window', 30.0,
          'Two writers that each commanded a drive (MOVE with distance > 0) within this long '
          "(s) are two commanders: ERROR on /diagnostics. Longer than a planner's window "
          'plus a scan.', 0.1, 3600.0),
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
    Param('odom_frame', 'odom', 'Frame of the odometry; relative to the '
          'namespace unless it starts with /.'),
    Param('base_frame', 'base_link', 'Frame of the robot base; relative to the '
          'namespace unless it starts with /.'),
    Param('world_frame', 'world', 'Frame of the ground truth; relative to the '
          'namespace unless it starts with /.'),
)

_LEVELS = {base_core.OK: OK, base_core.WARN: WARN, base_core.ERROR: ERROR}
_KINDS = {MotionCommand.STOP: base_core.STOP, MotionCommand.MOVE: base_core.MOVE}


def _base_config(values) -> BaseConfig:
    # Delivery delays are wall-clock: at a real-time factor k they take k times as long on
    # the simulated clock the stamps are on.
    return BaseConfig(max_window=values['max_window'],
                      max_command_age=values['max_command_age'] * values['real_time_factor'],
                      max_future=values['max_future'],
                      conflict_window=values['conflict_window'])


def _check(values) -> str | None:
    try:
        _base_config(values)
        RobotLimits(values['max_speed'], values['max_turn_rate'])
        ActuationNoise(values['distance_scale_stddev'], values['heading_stddev'])
    except ValueError as err:
        return str(err)
    return None


def command_from_msg(msg: MotionCommand, writer: bytes = b'') -> Command:
    """The core's view of a MotionCommand (an unknown mode keeps its number)."""
    return Command(_KINDS.get(msg.mode, f'mode {msg.mode}'), convert.seconds(msg.header.stamp),
                   msg.heading, msg.distance, msg.duration, writer)


def sequence_number(info) -> int | None:
    """The writer's publication sequence number from a subscription's message info (rclpy
    gives no publisher GID), None when the middleware does not say."""
    seq = info.get('publication_sequence_number') if isinstance(info, dict) else None
    return seq if isinstance(seq, int) and seq > 0 else None


class WmrSimNode(Node):
    """A turn-then-drive base in simulated time; the clock source of the whole simulation."""

    def __init__(self, **kwargs) -> None:
        super().__init__('wmr_sim', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=_check, on_change=self._on_params)
        p = self.params
        robot = SimRobot(RobotLimits(p['max_speed'], p['max_turn_rate']),
                         ActuationNoise(p['distance_scale_stddev'], p['heading_stddev']),
                         Pose2D(p['initial_x'], p['initial_y'], p['initial_yaw']),
                         seed=p['seed'])
        self.core = BaseCore(robot, _base_config(p.values))
        self.sim_time = SIM_START
        self.health = Health(self, 'base', 'wmr_sim', status=self._status,
                             extra=lambda: {'sim_time': f'{self.sim_time:.2f}',
                                            'moving': self.robot.moving,
                                            'writers_alive': self.core.writers_alive,
                                            'commanders': self.core.commanders})
        self._clock_pub = self.create_publisher(Clock, '/clock', 10)
        self._odom_pub = self.create_publisher(Odometry, 'odom', 10)
        self._truth_pub = self.create_publisher(PoseStamped, 'ground_truth/pose', 10)
        self.create_subscription(
            MotionCommand, 'cmd_motion', self._on_command, liveliness_qos(p['command_lease']),
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness))
        self._timer = None
        self._reset_timer()
        self._publish()

    @property
    def robot(self) -> SimRobot:
        """The simulated robot the core drives."""
        return self.core.robot

    def _on_params(self, values) -> None:
        self.core.config = _base_config(values)
        self._reset_timer()

    def _reset_timer(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        dt = 1.0 / self.params['rate_hz']
        self._timer = self.create_timer(dt / self.params['real_time_factor'], self._tick)

    def _status(self) -> tuple[bytes, str]:
        level, message = self.core.status()
        return _LEVELS[level], message

    def _report(self, notes) -> None:
        for n in notes:
            if n.kind == base_core.COUNT:
                self.health.count(n.counter)
            elif n.kind == base_core.PROBLEM:
                self.health.problem(n.counter, n.message)
            elif n.kind == base_core.ALERT:
                self.health.count(n.counter)
                self.get_logger().error(n.message)
            else:
                self.get_logger().info(n.message)

    def _on_liveliness(self, info) -> None:
        self._report(self.core.liveliness(info.alive_count, info.alive_count_change))

    def _on_command(self, msg: MotionCommand, info: dict) -> None:
        # Two arguments: rclpy then passes the message info (the writer's sequence number).
        cmd = command_from_msg(msg)
        writer = self.core.writer_of(sequence_number(info), cmd.kind, cmd.distance,
                                     self.sim_time)
        self._report(self.core.command(replace(cmd, writer=writer), self.sim_time))

    def _tick(self) -> None:
        dt = 1.0 / self.params['rate_hz']
        self.sim_time += dt
        self._report(self.core.tick(self.sim_time, dt))
        self._publish()

    def _frame(self, name: str) -> str:
        # Relative frame ids follow the namespace: robot1/odom under /robot1.
        return resolve_frame(self.params[name], self.get_namespace())

    def _publish(self) -> None:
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


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run wmr_sim wmr_sim_node`."""
    return run_node(WmrSimNode, 'wmr_sim_node', args)


if __name__ == '__main__':
    sys.exit(main())
