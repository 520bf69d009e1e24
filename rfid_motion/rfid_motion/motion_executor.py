"""motion_executor: executes MotionCommand windows on any base through ``cmd_vel``.

A thin adapter of :class:`rfid_motion.executor_core.ExecutorCore` (which decides): reads
``cmd_motion`` (with a finite liveliness lease, as a base must), odometry on ``odom`` (a QoS
that also hears best-effort publishers; one frame, the first seen or ``odom_frame``) and the
safety input ``safety_stop`` (std_msgs/Bool: true stops the base and aborts the window, and
holds until false), sends ``cmd_vel`` at ``rate_hz`` while a window runs, and publishes what
each window came to on ``motion_result`` (MotionResult) and its health on /diagnostics.

The type on ``cmd_vel`` is the one its subscribers take (``twist_stamped: auto``, from the
graph, looked at once a second and at each command), or ``Twist`` / ``TwistStamped`` as
chosen (``false`` / ``true``); a window that must drive while no subscriber takes that type
sends nothing that moves and ends aborted (``no base``) at ERROR. The graph also tells of a
second executor in the namespace (ERROR).
"""

from __future__ import annotations

from dataclasses import replace
import sys
import threading

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool

from rfid_core.names import OdomFrame, resolve_frame
from rfid_interfaces.msg import MotionCommand, MotionResult
from rfid_motion import executor_core as core_mod
from rfid_motion.executor_core import Command, ExecutorConfig, ExecutorCore, Result, Velocity
from rfid_ros import convert
from rfid_ros.health import ERROR, Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters
from rfid_ros.qos import liveliness_qos, odom_qos
from rfid_ros.settings_params import build, params_of

TWIST = 'geometry_msgs/msg/Twist'
TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'
_TYPES = {TWIST: Twist, TWIST_STAMPED: TwistStamped}
_SHORT = {TWIST: 'Twist', TWIST_STAMPED: 'TwistStamped'}


class ChoiceOrBool(Param):
    """A string choice that also takes a boolean (``true`` / ``false`` as older files set
    it): dynamically typed, so a robot file's YAML boolean and a string both load."""

    def descriptor(self) -> ParameterDescriptor:
        d = super().descriptor()
        d.dynamic_typing = True
        return d

    def check(self, value) -> str | None:
        if isinstance(value, bool):
            return None
        if isinstance(value, str) and value.lower() in self.choices:
            return None
        return f'{self.name} must be one of {", ".join(self.choices)}, got {value!r}'


def stamped_mode(value: object) -> bool | None:
    """``twist_stamped`` as True (TwistStamped), False (Twist) or None (auto)."""
    if isinstance(value, bool):
        return value
    return {'true': True, 'false': False}.get(str(value).lower())


def choose_type(stamped: bool | None, subscriber_types: list[str],
                current: str | None) -> tuple[str | None, str | None]:
    """The type to send on cmd_vel and why it reaches no base (None: it does), from the
    types its subscribers take. Auto (``stamped`` None) takes the type most subscribers
    take (TwistStamped on a tie, as Jazzy's Nav2 and ros2_control default to), keeping
    ``current`` while it still has a taker."""
    takers = {t: subscriber_types.count(t) for t in _TYPES}
    others = sorted({t for t in subscriber_types if t not in _TYPES})
    if stamped is None:
        if current in _TYPES and takers[current]:
            chosen = current
        elif takers[TWIST] or takers[TWIST_STAMPED]:
            chosen = TWIST if takers[TWIST] > takers[TWIST_STAMPED] else TWIST_STAMPED
        else:
            chosen = current
    else:
        chosen = TWIST_STAMPED if stamped else TWIST
    if chosen is not None and takers[chosen]:
        return chosen, None
    setting = 'auto' if stamped is None else str(stamped).lower()
    if not subscriber_types:
        return chosen, (f'no subscriber on cmd_vel (twist_stamped: {setting}): nothing would '
                        'move the base')
    seen = ', '.join(_SHORT.get(t, t) for t in sorted(takers) if takers[t]) or ''
    seen = ', '.join(v for v in (seen, ', '.join(others)) if v)
    sends = _SHORT[chosen] if chosen else 'Twist or TwistStamped only'
    return chosen, (f'the subscribers of cmd_vel take {seen}, the executor sends {sends} '
                    f'(twist_stamped: {setting})')


PARAMS = (
    *params_of(ExecutorConfig),
    Param('command_lease', 1.0,
          'Liveliness lease requested on cmd_motion (AUTOMATIC, s of wall clock): a writer is '
          'lost after this long without a sign of life, and the robot stands still when the '
          'last one is; writers must offer a shorter lease to be heard. 0: not watched.',
          0.0, 3600.0, read_only=True),
    ChoiceOrBool('twist_stamped', 'auto',
                 'The type sent on cmd_vel: auto (the type its subscribers take, from the '
                 'graph), true (geometry_msgs/TwistStamped) or false (Twist); booleans are '
                 'taken as true / false.', choices=('auto', 'true', 'false'), read_only=True),
    Param('odom_frame', '',
          'The odometry frame (header.frame_id) followed; odometry in any other frame is '
          'refused and counted. Empty: the first frame seen.', read_only=True),
    Param('safety_required', False,
          'Drive only once the safety input (safety_stop, std_msgs/Bool) has said false: '
          'with a bumper or hazard node wired in, a missing one keeps the robot still, and '
          'the loss of its last publisher stops it.', read_only=True),
    Param('base_frame', 'base_link', 'frame_id of TwistStamped commands.'),
    Param('dry_run', False,
          'Publish nothing on cmd_vel: windows are executed against odometry as usual (so '
          'they end aborted when the base does not move), for a first run on a robot that '
          'scans and plans but must not drive. Read-only: driving takes a restart.',
          read_only=True),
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
           core_mod.INVALID: MotionResult.REASON_INVALID,
           core_mod.SAFETY: MotionResult.REASON_SAFETY_STOP,
           core_mod.ODOM_JUMP: MotionResult.REASON_ODOM_JUMP,
           core_mod.NOT_FOLLOWING: MotionResult.REASON_NOT_FOLLOWING,
           core_mod.NO_BASE: MotionResult.REASON_NO_BASE}


def executor_config(values) -> ExecutorConfig:
    """The core's config from the node's parameter values (ValueError with the reason)."""
    return replace(build(ExecutorConfig, values), check_progress=not values['dry_run'])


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
        self._odom = OdomFrame(p['odom_frame'])
        self.health = Health(self, 'executor', 'motion_executor', status=self._status,
                             extra=self._extra)
        self._stamped = stamped_mode(p['twist_stamped'])
        self._cmd_topic = self.resolve_topic_name('cmd_vel')
        self._cmd_type: str | None = None
        self._cmd_pub = None
        if self._stamped is not None:
            self._use_type(TWIST_STAMPED if self._stamped else TWIST)
        self._result_pub = self.create_publisher(MotionResult, 'motion_result', 10)
        self.create_subscription(Odometry, 'odom', self._on_odom, odom_qos())
        self.create_subscription(
            MotionCommand, 'cmd_motion', self._on_command, liveliness_qos(p['command_lease']),
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness))
        # Reliable and volatile: it hears every publisher of the stop (a transient-local
        # subscription would hear no volatile one).
        self.create_subscription(
            Bool, 'safety_stop', self._on_safety,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_safety_writers))
        if p['safety_required']:
            self.core.safety(True, 'safety_required and no false heard on safety_stop yet',
                             self._now())
        self._timer = None
        self._reset_timer()
        # First look after a second (discovery), then once a second and at each command.
        self._graph_timer = self.create_timer(1.0, self._check_graph)

    # --- adapters --------------------------------------------------------------------------

    def _now(self) -> float:
        return convert.clock_seconds(self.get_clock())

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

    def _use_type(self, msgtype: str) -> None:
        """Send ``msgtype`` on cmd_vel from now on: one publisher, of that type only (two
        types on one topic confuse other tools)."""
        if msgtype == self._cmd_type:
            return
        if self._cmd_pub is not None:
            self.destroy_publisher(self._cmd_pub)
        self._cmd_type = msgtype
        try:
            self._cmd_pub = self.create_publisher(_TYPES[msgtype], 'cmd_vel', 10)
        except RCLError as err:
            # One process (one DDS participant) holds cmd_vel with the other type already.
            self._cmd_pub = None
            self.get_logger().error(f'cannot send {_SHORT[msgtype]} on {self._cmd_topic}: '
                                    f'{err}')
            return
        self.get_logger().info(f'sending {_SHORT[msgtype]} on {self._cmd_topic}')

    def _check_graph(self) -> None:
        """What the graph says of cmd_vel (who takes which type) and of other executors."""
        try:
            subs = self.get_subscriptions_info_by_topic(self._cmd_topic)
            pubs = self.get_publishers_info_by_topic(self._cmd_topic)
            results = self.get_publishers_info_by_topic(self._result_pub.topic_name)
        except Exception as err:  # a context going down: the next look will tell
            self.get_logger().debug(f'graph not readable: {err}')
            return
        with self._lock:
            chosen, problem = choose_type(self._stamped, [s.topic_type for s in subs],
                                          self._cmd_type)
            if chosen is not None:
                self._use_type(chosen)
            if problem is None and self._cmd_pub is None:
                problem = f'cannot send {_SHORT.get(chosen, chosen)} on {self._cmd_topic}'
            if self.params['dry_run']:
                problem = None  # nothing is sent: no base is needed
            self._act(self.core.base(problem))
            me = (self.get_name(), self.get_namespace())
            twins = sum(1 for q in pubs if (q.node_name, q.node_namespace) == me)
            twins -= 1 if self._cmd_pub is not None else 0
            others = len(results) - 1
            peer = None
            if twins > 0 or others > 0:
                peer = (f'a second motion executor in {self.get_namespace()}: '
                        f'{max(others, 0)} other publisher(s) of motion_result, '
                        f'{max(twins, 0)} other cmd_vel publisher(s) of a node named '
                        f'{self.get_fully_qualified_name()} (two bringups in one namespace?)')
            self._act(self.core.peers(peer))

    def _extra(self) -> dict[str, object]:
        c = self.core
        last = c.last_result
        values: dict[str, object] = {'writers_alive': c.writers_alive,
                                     'writers_lapsed': c.writers_lost,
                                     'commanders': c.commanders, 'busy': c.busy,
                                     'cmd_vel_type': _SHORT.get(self._cmd_type, 'none'),
                                     'odom_frame': self._odom.frame or 'none yet',
                                     'safety_stop': c.safety_stop or 'released'}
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
                self._result_pub.publish(result_msg(a, now, self._odom.frame))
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
        if self._cmd_pub is None:
            return  # auto, and nothing on cmd_vel yet: the core holds the window
        twist = Twist()
        twist.linear.x, twist.angular.z = float(v.linear), float(v.angular)
        if self._cmd_type == TWIST_STAMPED:
            msg = TwistStamped(twist=twist)
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = resolve_frame(self.params['base_frame'],
                                                self.get_namespace())
            self._cmd_pub.publish(msg)
        else:
            self._cmd_pub.publish(twist)

    def _on_odom(self, msg: Odometry) -> None:
        with self._lock:
            refused = self._odom.refuse(msg.header.frame_id)
            if refused:
                self.core.odom_frame_problem = refused
                self.health.problem('wrong_odom_frame', refused)
                return
            twist = msg.twist.twist
            self._act(self.core.odom(convert.pose2d(msg.pose.pose), self._now(),
                                     convert.seconds(msg.header.stamp), twist.linear.x,
                                     twist.angular.z))

    def _on_liveliness(self, info) -> None:
        with self._lock:
            self._act(self.core.liveliness(info.alive_count, info.alive_count_change,
                                           info.not_alive_count, info.not_alive_count_change))

    def _on_safety(self, msg: Bool) -> None:
        with self._lock:
            self._act(self.core.safety(bool(msg.data), 'safety_stop is true', self._now()))

    def _on_safety_writers(self, info) -> None:
        # With safety_required, a bumper node that dies is a stop, not a silent release.
        if self.params['safety_required'] and info.alive_count == 0 and (
                info.alive_count_change < 0 or info.not_alive_count_change > 0):
            with self._lock:
                self._act(self.core.safety(True, 'the last publisher of safety_stop is gone',
                                           self._now()))

    def _on_command(self, msg: MotionCommand, info: dict) -> None:
        # Two arguments: rclpy then passes the message info (the writer's sequence number).
        self._check_graph()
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
