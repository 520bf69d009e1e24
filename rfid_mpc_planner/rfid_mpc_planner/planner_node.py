"""planner_node: target estimates in, the first window's (heading, distance) command out.

A thin adapter of :class:`rfid_mpc_planner.approach.ApproachCore`, which holds the approach:
the goal, the window gate (plan only from a scan that started once the last window was
over), the decision, the stop radius and the watchdog. This node declares the parameters
(derived from the settings dataclasses), converts messages into the core's events and its
actions into messages: MotionCommand on ``cmd_motion`` (a STOP carries a typed ``outcome``
beside its ``reason``), the plan as a nav_msgs/Path on ``rfid/plan``, the feedback and result
of the ``approach_tag`` action (one goal at a time; with ``autostart`` an approach also runs
by itself on whatever the localizer reports), and /diagnostics.

The motion executor's report of each window (MotionResult on ``motion_result``) is checked
by the core against the windows this planner commanded and counted on /diagnostics
(``windows.done``, ``windows.aborted.<reason>``, ``windows.refused``; malformed or foreign
reports as ``bad_motion_results`` / ``unknown_window_results``); a window of the current
approach that was not done is logged at WARN, and the latest report goes out in the
action's feedback (``last_result``, ``result_window``).

The goal is driven from the estimate callback and completed there: the execute callback only
awaits a future, so it never blocks an executor. An exception in any callback commands STOP
and ends the approach with the reason.

A goal that names its tag (``epc``) makes it the tag the reader looks for: before the
approach starts, the planner sets the reader's ``target_epc`` through its parameter service
(``rfid_reader/set_parameters``, relative to the planner's namespace). The reader validates
it; a refused EPC, or a reader that does not answer within ``READER_TIMEOUT``, aborts the
goal with the reason. An empty ``epc`` keeps the reader's current target. With no reader of
that name on the network at all, the goal goes on with a warning (the reads then are of the
reader's own target).

The commands offer MANUAL_BY_TOPIC liveliness (``liveliness_lease``), asserted by a timer of
this node: the base stops by itself when the node dies or its Python hangs (its executor no
longer runs the timer), not only when the process is gone; and a MOVE never lasts longer
than the planner's own window.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import sys
import threading
import traceback

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.task import Future

from rfid_core.epc import MAX_EPC_CHARS, normalise_epc
from rfid_core.names import relative_status_name, resolve_frame
from rfid_core.settings import setting, validate
from rfid_interfaces.action import ApproachTag
from rfid_interfaces.msg import MotionCommand, MotionResult, TargetEstimate
from rfid_mpc_planner.approach import (
    ApproachCore,
    ApproachSettings,
    Command,
    Count,
    cross_check,
    Feedback,
    GateSettings,
    Log,
    Outcome,
    plan_poses,
    PlannerEstimate,
    PlannerSettings,
    Problem,
    Result,
    WindowOutcome,
    WindowReason,
    WindowReport,
    WindowStatus,
)
from rfid_mpc_planner.config import MpcConfig, with_model_edges
from rfid_mpc_planner.mpc import Plan
from rfid_mpc_planner.search import SearchConfig
from rfid_mpc_planner.watchdog import WatchdogConfig
from rfid_ros.convert import clock_seconds, seconds, stamp
from rfid_ros.health import Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Parameters
from rfid_ros.qos import liveliness_qos
from rfid_ros.sensor_params import sensor_model_from, SENSOR_PARAMS
from rfid_ros.settings_params import build, params_of


@dataclass(frozen=True)
class LinkSettings:
    """The node's own settings: its QoS, its frame, whether it starts by itself."""

    liveliness_lease: float = setting(
        0.5, 'Liveliness lease offered on cmd_motion (MANUAL_BY_TOPIC, asserted by this '
        "node's own timer; s of wall clock); shorter than the lease the base requests. 0: "
        'none offered.', 0.0, 3600.0, read_only=True)
    estimate_lease: float = setting(
        1.0, 'Liveliness lease requested on rfid/estimate (s of wall clock): its publisher is '
        'lost after this long without a sign of life, and must offer a shorter lease to be '
        'heard at all. 0: liveliness not watched.', 0.0, 3600.0, read_only=True)
    autostart: bool = setting(True, 'Approach whatever the localizer reports, without a goal.')
    frame_id: str = setting('base_link', 'Frame of the commands (the robot base); relative '
                            "to the node's namespace unless it starts with /.")

    def __post_init__(self) -> None:
        validate(self)


# Settings of the core the node does not expose; the probe edges and scan angles are the
# sensor model's (sensor.*, the localizer's belief), not parameters of their own.
_MPC_FIXED = ('gate_heading', 'probe_edges', 'scan_angles')
_SEARCH_FIXED = ('look_back',)
_SEARCH = 'search.'

PARAMS = tuple(params_of(MpcConfig, exclude=_MPC_FIXED) + params_of(ApproachSettings)
               + params_of(GateSettings) + params_of(WatchdogConfig)
               + params_of(SearchConfig, _SEARCH, exclude=_SEARCH_FIXED)
               + params_of(LinkSettings) + list(SENSOR_PARAMS))

# How often a cancelled goal is checked for completion (s, steady clock).
_CANCEL_POLL = 0.05
# How often the watchdog checks the estimate timeout and the fault budget (s, node clock).
_WATCH_PERIOD = 0.5
# Liveliness is asserted this many times per lease: a late timer still keeps it.
_ASSERTS_PER_LEASE = 4

# The reader whose target_epc a goal's epc sets (relative: the planner's namespace), and how
# long it has to answer (s, steady clock).
READER_NODE = 'rfid_reader'
READER_TIMEOUT = 5.0

# The core's outcomes as the message's constants, by name.
OUTCOMES = {o: getattr(MotionCommand, f'OUTCOME_{o.name}') for o in Outcome}

# MotionResult's STATUS_* / REASON_* values as the core's names (same names).
STATUSES = {getattr(MotionResult, f'STATUS_{s.name}'): s for s in WindowStatus}
REASONS = {getattr(MotionResult, f'REASON_{r.name}'): r for r in WindowReason}


def window_report(msg: MotionResult) -> WindowReport:
    """The core's event of a MotionResult (unknown status / reason values: None)."""
    return WindowReport(STATUSES.get(msg.status), REASONS.get(msg.reason), msg.scan_id,
                        msg.executed_turn, msg.executed_distance, msg.elapsed,
                        (msg.status, msg.reason), msg, msg.distance,
                        seconds(msg.header.stamp))


def planner_settings(values) -> PlannerSettings:
    """The core's settings from the node's parameter values (ValueError with the reason)."""
    try:
        model = sensor_model_from(values)
    except ValueError as err:
        raise ValueError(f'sensor: {err}') from None
    return PlannerSettings(
        mpc=with_model_edges(build(MpcConfig, values, exclude=_MPC_FIXED), model),
        approach=build(ApproachSettings, values), gate=build(GateSettings, values),
        watchdog=build(WatchdogConfig, values),
        search=build(SearchConfig, values, _SEARCH, exclude=_SEARCH_FIXED))


def _check(values) -> str | None:
    try:
        settings = planner_settings(values)
        build(LinkSettings, values)
    except ValueError as err:
        return str(err)
    return cross_check(settings)


def motion_command(c: Command, now: float, frame_id: str) -> MotionCommand:
    """The message of a core command, stamped ``now`` (s)."""
    cmd = MotionCommand()
    cmd.header.stamp = stamp(now)
    cmd.header.frame_id = frame_id
    cmd.mode = MotionCommand.MOVE if c.move else MotionCommand.STOP
    cmd.outcome = OUTCOMES[c.outcome]
    cmd.scan_id = int(c.scan_id) & 0xFFFFFFFF
    cmd.reason = c.reason
    if c.move:
        cmd.heading = c.heading
        cmd.distance = c.distance
        cmd.duration = c.duration
        cmd.next_heading = c.next_heading
        cmd.next_distance = c.next_distance
        cmd.cost = c.cost
    return cmd


def _level(level) -> int:
    """A DiagnosticStatus level (a one-byte bytes in rclpy) as an int; -1 if unreadable."""
    value = level[0] if isinstance(level, (bytes, bytearray)) and level else level
    return value if isinstance(value, int) else -1


class PlannerNode(Node):
    """Receding-horizon approach: plan from each fresh estimate, apply the first window."""

    def __init__(self, **kwargs) -> None:
        super().__init__('rfid_planner', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=_check, on_change=self._on_params)
        self.health = Health(self, 'planner', self._hardware_id, status=self._status)
        self._lock = threading.RLock()
        self.core = ApproachCore(planner_settings(self.params.values), self._clock_time())
        # The action goal being executed: its handle and the future its execute callback
        # awaits (resolved with the core's Result).
        self._goal = None
        self._goal_done: Future | None = None
        self._last_cmd = MotionCommand()
        # The latest report of a window of the current approach (feedback).
        self._last_result = MotionResult()
        self._result_window = 0
        lease = float(self.params['liveliness_lease'])
        self._pub = self.create_publisher(MotionCommand, 'cmd_motion',
                                          liveliness_qos(lease, manual=True))
        self._plan_pub = self.create_publisher(Path, 'rfid/plan', 10)
        events = SubscriptionEventCallbacks(
            liveliness=self._guarded(self._on_estimate_liveliness))
        self.create_subscription(TargetEstimate, 'rfid/estimate',
                                 self._guarded(self._on_estimate),
                                 liveliness_qos(self.params['estimate_lease']),
                                 event_callbacks=events)
        self.create_subscription(MotionResult, 'motion_result',
                                 self._guarded(self._on_motion_result), 10)
        self.create_subscription(DiagnosticArray, '/diagnostics',
                                 self._guarded(self._on_diagnostics), 50)
        self.create_timer(_WATCH_PERIOD, self._guarded(self._watch))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if lease > 0.0:
            # From this node's executor: a hung node stops asserting, and the base stops.
            self.create_timer(lease / _ASSERTS_PER_LEASE, self._pub.assert_liveliness,
                              clock=steady)
        if self.params['autostart']:
            self._start()
        group = ReentrantCallbackGroup()
        self._action = ActionServer(self, ApproachTag, 'approach_tag',
                                    execute_callback=self._execute,
                                    goal_callback=self._on_goal,
                                    cancel_callback=self._on_cancel,
                                    callback_group=group)
        self.create_timer(_CANCEL_POLL, self._complete_cancel, callback_group=group,
                          clock=steady)
        self._reader_params = self.create_client(SetParameters,
                                                 f'{READER_NODE}/set_parameters',
                                                 callback_group=group)

    # --- state, as the tests and the system see it -----------------------------------------

    @property
    def active(self) -> bool:
        return self.core.active

    @property
    def windows(self) -> int:
        return self.core.windows

    @property
    def outcome(self) -> str:
        """The reason the last approach ended with ('arrived' on arrival; '' while running)."""
        return self.core.reason

    def _on_params(self, values) -> None:
        with self._lock:
            self.core.configure(planner_settings(values))

    def _now(self) -> float:
        return clock_seconds(self.get_clock())

    def _clock_time(self) -> float | None:
        """The node's time, None while simulated time is not set yet."""
        now = self._now()
        return now if now > 0.0 else None

    def _hardware_id(self) -> str:
        p = self.params
        return f'MPC planner (mode {p["mode"]}, alpha {p["alpha"]:g}, eps {p["eps"]:g} m)'

    def _status(self) -> tuple[bytes, str]:
        warn, text = self.core.status()
        return (WARN if warn else OK), text

    # --- the core's actions ----------------------------------------------------------------

    def _act(self, actions) -> None:
        for a in actions:
            if isinstance(a, Command):
                self._publish(a)
            elif isinstance(a, Feedback):
                self._feedback(a.window, a.token)
            elif isinstance(a, Result):
                if self._goal_done is not None and not self._goal_done.done():
                    self._goal_done.set_result(a)
            elif isinstance(a, WindowOutcome):
                if a.current and isinstance(a.report.token, MotionResult):
                    self._last_result = a.report.token
                    self._result_window = a.window
                    self._feedback(self.core.windows, self.core.final)
            elif isinstance(a, Problem):
                self.health.problem(a.key, a.text)
            elif isinstance(a, Count):
                self.health.count(a.key)
            elif isinstance(a, Log):
                # Two call sites: rclpy refuses one call site logging at two severities.
                if a.level == 'info':
                    self.get_logger().info(a.text)
                else:
                    self.get_logger().warning(a.text)

    def _feedback(self, window: int, estimate) -> None:
        if self._goal is None:
            return
        est = estimate if isinstance(estimate, TargetEstimate) else TargetEstimate()
        self._goal.publish_feedback(ApproachTag.Feedback(
            window=window, estimate=est, command=self._last_cmd,
            last_result=self._last_result, result_window=self._result_window))

    def _start(self, stop_radius: float = 0.0) -> None:
        self._last_result = MotionResult()
        self._result_window = 0
        self._act(self.core.start(self._clock_time(), stop_radius))

    def _publish(self, c: Command) -> None:
        cmd = motion_command(c, self._now(),
                             resolve_frame(self.params['frame_id'], self.get_namespace()))
        self.health.count('move_commands' if c.move else 'stop_commands')
        self._last_cmd = cmd
        self._pub.publish(cmd)
        if c.move and c.plan is not None:
            self._publish_plan(c.plan, cmd)

    def _publish_plan(self, p: Plan, cmd: MotionCommand) -> None:
        path = Path()
        path.header = cmd.header
        for x, y, yaw in plan_poses(Plan(p.headings[:2], p.distances[:2], p.cost, (), False)):
            pose = PoseStamped()
            pose.header = cmd.header
            pose.pose.position.x = x
            pose.pose.position.y = y
            pose.pose.orientation.z = math.sin(yaw / 2.0)
            pose.pose.orientation.w = math.cos(yaw / 2.0)
            path.poses.append(pose)
        self._plan_pub.publish(path)

    # --- events ----------------------------------------------------------------------------

    def _guarded(self, callback):
        """``callback``, but an exception in it commands STOP and ends the approach instead
        of ending the node's spin with the robot still executing its last window."""
        def run(*args):
            try:
                return callback(*args)
            except Exception as err:  # any failure must end in a STOP
                self.get_logger().error(f'planner error in {callback.__name__}: '
                                        f'{traceback.format_exc()}')
                with self._lock:
                    self._act(self.core.error(callback.__name__, err, self._clock_time()))
                return None
        return run

    def _on_estimate_liveliness(self, info) -> None:
        with self._lock:
            if info.alive_count == 0 and info.alive_count_change < 0:
                self._act(self.core.writer(False, self._clock_time()))
            elif info.alive_count > 0 and info.alive_count_change > 0:
                self._act(self.core.writer(True, self._clock_time()))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        # fault_statuses name this robot's nodes relative to its namespace (see names.py).
        ns = self.get_namespace()
        levels = [(relative_status_name(s.name, ns), _level(s.level), s.message)
                  for s in msg.status]
        with self._lock:
            self._act(self.core.statuses(levels, self._clock_time()))

    def _watch(self) -> None:
        with self._lock:
            self._act(self.core.tick(self._clock_time()))

    def _on_estimate(self, msg: TargetEstimate) -> None:
        estimate = PlannerEstimate.of(msg)
        with self._lock:
            self._act(self.core.estimate(estimate, self._clock_time(),
                                         seconds(msg.header.stamp), seconds(msg.scan_start),
                                         msg.scan_id, msg))

    def _on_motion_result(self, msg: MotionResult) -> None:
        with self._lock:
            self._act(self.core.motion_result(window_report(msg), self._clock_time()))

    def on_shutdown(self) -> None:
        """A planner that goes away leaves the robot stopped."""
        with self._lock:
            self._act(self.core.shutdown(self._clock_time()))

    def destroy_node(self) -> None:
        # The action server first: left to the node, its pending take fails on a destroyed
        # handle and the failure is reported as never retrieved.
        self._action.destroy()
        super().destroy_node()

    # --- the approach_tag action -----------------------------------------------------------

    def _on_goal(self, goal: ApproachTag.Goal) -> GoalResponse:
        with self._lock:
            reason = self.core.accept_goal(goal.stop_radius)
            if reason:
                epc = goal.epc[:MAX_EPC_CHARS]  # a hostile one must not fill the log
                self.get_logger().warn(f'approach goal (epc {epc!r}) rejected: {reason}')
                self.health.count('goals_rejected')
                return GoalResponse.REJECT
            return GoalResponse.ACCEPT

    async def _target_tag(self, epc: str) -> str:
        """Make the goal's ``epc`` the reader's target; why that failed, or ''."""
        try:
            # Refused here, reader or not: separators only would mean "any tag".
            normalise_epc(epc)
        except ValueError as err:
            return f'goal epc refused: {err}'
        epc = epc.strip()
        if not epc:
            return ''  # keep the reader's current target
        if not self._reader_params.service_is_ready():
            self.get_logger().warn(f'approach goal names tag {epc}, but no reader '
                                   f'{READER_NODE!r} answers: its target stays as it is')
            self.health.count('goal_epc_unset')
            return ''
        value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=epc)
        request = SetParameters.Request(
            parameters=[ParameterMsg(name='target_epc', value=value)])
        answered = Future()
        call = self._reader_params.call_async(request)
        call.add_done_callback(lambda f: answered.done() or answered.set_result(f.result()))
        timer = self.create_timer(
            READER_TIMEOUT, lambda: answered.done() or answered.set_result(None),
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        try:
            response = await answered
        finally:
            self.destroy_timer(timer)
        if response is None or not response.results:
            return (f'reader {READER_NODE!r} did not take target_epc {epc!r} within '
                    f'{READER_TIMEOUT:g} s')
        if not response.results[0].successful:
            return f'reader refused target_epc {epc!r}: {response.results[0].reason}'
        return ''

    async def _execute(self, goal_handle) -> ApproachTag.Result:
        request = goal_handle.request
        refused = await self._target_tag(request.epc)
        if refused:
            with self._lock:
                self.get_logger().warn(f'approach goal aborted: {refused}')
                self.health.count('goals_bad_epc')
                goal_handle.abort()
                self.core.release_goal()
            return ApproachTag.Result(outcome=ApproachTag.Result.OUTCOME_FAILED, success=False,
                                      reason=refused)
        done = Future()
        with self._lock:
            self._goal = goal_handle
            self._goal_done = done
            self._start(request.stop_radius)
            self.health.count('goals_accepted')
            self.get_logger().info(f'approach goal accepted (epc {request.epc or "any"}, stop '
                                   f'radius {self.core.stop_radius} m)')
        result: Result = await done
        with self._lock:
            final = result.token if isinstance(result.token, TargetEstimate) else None
            msg = ApproachTag.Result(outcome=OUTCOMES[result.outcome], success=result.success,
                                     windows=result.windows, elapsed=result.elapsed,
                                     final_estimate=final or TargetEstimate(),
                                     reason='' if result.success else result.reason)
            if result.outcome is Outcome.CANCELED:
                goal_handle.canceled()
            elif result.success:
                goal_handle.succeed()
            else:
                goal_handle.abort()
            self._goal = None
            self._goal_done = None
            self.core.release_goal()
        return msg

    def _on_cancel(self, goal_handle) -> CancelResponse:
        with self._lock:
            if goal_handle is not self._goal or self._goal_done is None:
                return CancelResponse.REJECT
            self._act(self.core.cancel(self._clock_time()))
            return CancelResponse.ACCEPT

    def _complete_cancel(self) -> None:
        # The goal may only end as canceled once the server has moved it to CANCELING.
        with self._lock:
            if self.core.cancelling and self._goal is not None and \
                    self._goal.is_cancel_requested:
                self._act(self.core.complete_cancel(self._clock_time()))


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_mpc_planner planner_node`."""
    return run_node(PlannerNode, 'planner_node', args)


if __name__ == '__main__':
    sys.exit(main())
