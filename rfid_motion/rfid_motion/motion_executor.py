"""motion_executor: executes MotionCommand windows on any base through ``cmd_vel``.

A thin adapter of :class:`rfid_motion.executor_core.ExecutorCore` (which decides): reads
``cmd_motion`` (with a finite liveliness lease, as a base must) and odometry on ``odom`` (a
QoS that also hears best-effort publishers), sends ``cmd_vel`` at ``rate_hz``
(``geometry_msgs/Twist``, or ``TwistStamped`` with ``twist_stamped: true``) while a window
runs, and publishes what each window came to on ``motion_result`` (MotionResult) and its
health on /diagnostics.
"""

from __future__ import annotations

import sys
import threading

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node

from rfid_core.names import resolve_frame
from rfid_interfaces.msg import MotionCommand, MotionResult
from rfid_motion import executor_core as core_mod
from rfid_motion.executor_core import Command, ExecutorConfig, ExecutorCore, Result, Velocity
from rfid_ros import convert
from rfid_ros.health import ERROR, Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters
from rfid_ros.qos import liveliness_qos, odom_qos

PARAMS = (
    Param('rate_hz', 20.0, 'cmd_vel messages per second while a window runs.', 1.0, 200.0),
    Param('max_linear_speed', 0.25, 'Top forward speed (m/s).', 1e-3, 5.0),
    Param('max_angular_speed', 1.0, 'Top turn rate (rad/s).', 1e-3, 10.0),
    Param('linear_accel', 0.5, 'Forward acceleration and deceleration limit (m/s^2).',
          1e-3, 50.0),
    Param('angular_accel', 2.0, 'Angular acceleration and deceleration limit (rad/s^2).',
          1e-3, 100.0),
    Param('heading_tolerance', 0.01,
          'The turn is done within this of the commanded heading (rad).', 1e-4, 0.5),
    Param('distance_tolerance', 0.005,
          'The drive is done within this of the commanded distance (m).', 1e-4, 0.5),
    Param('heading_gain', 2.0,
          'Turn rate per radian of heading error while driving (1/s).', 0.01, 50.0),
    Param('odom_timeout', 0.5,
          'Odometry older than this is stale (s, node clock): the window is aborted and '
          'MOVEs are refused until it comes again.', 0.01, 60.0),
    Param('response_delay', 0.0,
          'How long a velocity command takes to show in odometry beyond the age of its '
          'stamp (s): the finish allows for it (predicts that far ahead, slows the last bit '
          'down). 0: only the measured age of odometry. In simulation the bringup sets 10 ms '
          'of wall clock times the real-time factor.', 0.0, 2.0),
    Param('max_window', 15.0,
          'Longest command duration accepted (s): no single command drives for longer '
          "without a fresh one (longer than the planner's window, 10 s by default).",
          0.1, 3600.0),
    Param('max_command_age', 1.0,
          'Commands stamped longer ago than this (s, node clock) are refused as stale. In '
          'simulation the bringup sets it to 1 s of wall clock times the real-time factor. '
          'A command whose window is already over is refused whatever its age.', 0.0, 3600.0),
    Param('max_future', 0.5,
          'Commands stamped further ahead than this (s) are refused.', 0.0, 60.0),
    Param('conflict_window', 30.0,
          'Two writers that each commanded a drive (MOVE with distance > 0) within this long '
          '(s) are two commanders: ERROR on /diagnostics.', 0.1, 3600.0),
    Param('command_lease', 1.0,
          'Liveliness lease requested on cmd_motion (AUTOMATIC, s of wall clock): a writer is '
          'lost after this long without a sign of life, and the robot stands still when the '
          'last one is; writers must offer a shorter lease to be heard. 0: not watched.',
          0.0, 3600.0, read_only=True),
    Param('twist_stamped', False,
          'Send geometry_msgs/TwistStamped on cmd_vel (else Twist).', read_only=True),
    Param('base_frame', 'base_link', 'frame_id of TwistStamped commands.'),
    Param('dry_run', False,
          'Publish nothing on cmd_vel: windows are executed against odometry as usual (so '
          'they end aborted when the base does not move), for a first run on a robot that '
          'scans and plans but must not drive. Read-only: driving takes a restart.',
          read_only=True),
    Param('idle_zero_ticks', 3,
          'Zero velocities sent after a window ends (one per tick), so one lost message '
          'cannot leave the base moving until its own timeout.', 0, 100),
)

_LEVELS = {core_mod.OK: OK, core_mod.WARN: WARN, core_mod.ERROR: ERROR}
_KINDS = {MotionCommand.STOP: core_mod.STOP, MotionCommand.MOVE: core_mod.MOVE}
_STATUS = {core_mod.DONE: MotionResult.STATUS_DONE, core_mod.ABORTED: MotionResult.STATUS_ABORTED,
           core_mod.REFUSED: MotionResult.STATUS_REFUSED}
_REASON = {core_mod.NONE: MotionResult.REASON_NONE, core_mod.STOPPED: MotionResult.REASON_STOP,
           core_mod.REPLACED: MotionResult.REASON_REPLACED,
           core_mod.DURATION: MotionResult.REASON_DURATION,
           core_mod.ODOM_STALE: MotionResult.REASON_ODOM_STALE,
           core_mod.COMMANDER_LOST: MotionResult.REASON_COMMANDER_LOST,
           core_mod.SHUTDOWN: MotionResult.REASON_SHUTDOWN,
           core_mod.INVALID: MotionResult.REASON_INVALID}


def executor_config(values) -> ExecutorConfig:
    """The core's config from the node's parameter values (ValueError with the reason)."""
    return ExecutorConfig(
        max_window=values['max_window'], max_command_age=values['max_command_age'],
        max_future=values['max_future'], conflict_window=values['conflict_window'],
        max_linear_speed=values['max_linear_speed'],
        max_angular_speed=values['max_angular_speed'], linear_accel=values['linear_accel'],
        angular_accel=values['angular_accel'], heading_tolerance=values['heading_tolerance'],
        distance_tolerance=values['distance_tolerance'], heading_gain=values['heading_gain'],
        odom_timeout=values['odom_timeout'], rate_hz=values['rate_hz'],
        response_delay=values['response_delay'],
        idle_zero_ticks=values['idle_zero_ticks'])


def _check(values) -> str | None:
    try:
        executor_config(values)
    except ValueError as err:
        return str(err)
    return None


def command_from_msg(msg: MotionCommand, writer: bytes = b'') -> Command:
    """The core's view of a MotionCommand (an unknown mode keeps its number)."""
    return Command(_KINDS.get(msg.mode, f'mode {msg.mode}'), convert.seconds(msg.header.stamp),
                   msg.heading, msg.distance, msg.duration, writer, msg.scan_id)


def result_msg(r: Result, now: float, frame: str) -> MotionResult:
    """A core Result as a MotionResult stamped ``now``."""
    msg = MotionResult(status=_STATUS[r.status], reason=_REASON[r.reason],
                       scan_id=r.scan_id & 0xFFFFFFFF, message=r.message)
    msg.header.stamp = convert.stamp(now)
    msg.header.frame_id = frame
    msg.command_stamp = convert.stamp(r.stamp)
    msg.heading, msg.distance, msg.duration = (float(v) for v in (r.heading, r.distance,
                                                                  r.duration))
    msg.executed_turn, msg.executed_distance, msg.elapsed = (
        float(v) for v in (r.turned, r.driven, r.elapsed))
    return msg


def sequence_number(info) -> int | None:
    """The writer's publication sequence number from a subscription's message info (rclpy
    gives no publisher GID), None when the middleware does not say."""
    seq = info.get('publication_sequence_number') if isinstance(info, dict) else None
    return seq if isinstance(seq, int) and seq > 0 else None


class MotionExecutor(Node):
    """Executes cmd_motion windows on a base through cmd_vel, closed loop on odometry."""

    def __init__(self, **kwargs) -> None:
        super().__init__('motion_executor', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=_check, on_change=self._on_params)
        p = self.params
        self.core = ExecutorCore(executor_config(p.values))
        # Callbacks may run on several threads (a MultiThreadedExecutor): one at a time.
        self._lock = threading.RLock()
        self._odom_frame = 'odom'
        self.health = Health(self, 'executor', 'motion_executor', status=self._status,
                             extra=self._extra)
        stamped = p['twist_stamped']
        self._cmd_pub = self.create_publisher(TwistStamped if stamped else Twist, 'cmd_vel', 10)
        self._result_pub = self.create_publisher(MotionResult, 'motion_result', 10)
        self.create_subscription(Odometry, 'odom', self._on_odom, odom_qos())
        self.create_subscription(
            MotionCommand, 'cmd_motion', self._on_command, liveliness_qos(p['command_lease']),
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness))
        self._timer = None
        self._reset_timer()

    # --- adapters --------------------------------------------------------------------------

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_params(self, values) -> None:
        with self._lock:
            self.core.config = executor_config(values)
            self._reset_timer()

    def _reset_timer(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(1.0 / self.params['rate_hz'], self._tick)

    def _status(self) -> tuple[bytes, str]:
        with self._lock:
            level, message = self.core.status(self._now())
        return _LEVELS[level], message

    def _extra(self) -> dict[str, object]:
        c = self.core
        last = c.last_result
        values: dict[str, object] = {'writers_alive': c.writers_alive,
                                     'commanders': c.commanders, 'busy': c.busy}
        values.update({f'results.{k}': v for k, v in sorted(c.results.items())})
        if last is not None:
            values['last_result'] = (f'{last.status} ({last.reason}): turned {last.turned:.3f} '
                                     f'rad, drove {last.driven:.3f} m')
        return values

    def _act(self, actions) -> None:
        now = self._now()
        for a in actions:
            if isinstance(a, Velocity):
                self._send(a)
            elif isinstance(a, Result):
                self._result_pub.publish(result_msg(a, now, self._odom_frame))
            elif a.kind == core_mod.COUNT:
                self.health.count(a.counter)
            elif a.kind == core_mod.PROBLEM:
                self.health.problem(a.counter, a.message)
            elif a.kind == core_mod.ALERT:
                self.health.count(a.counter)
                self.get_logger().error(a.message)
            else:
                self.get_logger().info(a.message)

    def _send(self, v: Velocity) -> None:
        if self.params['dry_run']:
            if v.linear or v.angular:
                self.health.count('dry_run_suppressed')
            return
        twist = Twist()
        twist.linear.x, twist.angular.z = float(v.linear), float(v.angular)
        if self.params['twist_stamped']:
            msg = TwistStamped(twist=twist)
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = resolve_frame(self.params['base_frame'],
                                                self.get_namespace())
            self._cmd_pub.publish(msg)
        else:
            self._cmd_pub.publish(twist)

    def _on_odom(self, msg: Odometry) -> None:
        with self._lock:
            self._odom_frame = msg.header.frame_id or self._odom_frame
            twist = msg.twist.twist
            self._act(self.core.odom(convert.pose2d(msg.pose.pose), self._now(),
                                     convert.seconds(msg.header.stamp), twist.linear.x,
                                     twist.angular.z))

    def _on_liveliness(self, info) -> None:
        with self._lock:
            self._act(self.core.liveliness(info.alive_count, info.alive_count_change))

    def _on_command(self, msg: MotionCommand, info: dict) -> None:
        # Two arguments: rclpy then passes the message info (the writer's sequence number).
        with self._lock:
            now = self._now()
            cmd = command_from_msg(msg)
            writer = self.core.writer_of(sequence_number(info), cmd.kind, cmd.distance, now)
            self._act(self.core.command(Command(cmd.kind, cmd.stamp, cmd.heading, cmd.distance,
                                                cmd.duration, writer, cmd.scan_id), now))

    def _tick(self) -> None:
        with self._lock:
            self._act(self.core.tick(self._now()))

    def on_shutdown(self) -> None:
        """An executor that goes away leaves the robot standing still."""
        with self._lock:
            self._act(self.core.shutdown(self._now()))


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_motion motion_executor`."""
    return run_node(MotionExecutor, 'motion_executor', args)


if __name__ == '__main__':
    sys.exit(main())
