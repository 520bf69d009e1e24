"""planner_node: target estimates in, the first window's (heading, distance) command out.

One command per control window: after a MOVE the planner waits for a scan that started once
the window was over (the robot stood still for the whole scan), plans from it and commands
again; inside the stop circle it commands STOP and the approach is over. A scan that does not
see the tag drives the search pattern instead; a search that gives up stops with 'tag not
found'. The decisions themselves live in :mod:`rfid_mpc_planner.approach`.

An approach runs either by itself (``autostart``: whatever the localizer reports) or as a goal
of the ``approach_tag`` action (rfid_interfaces/action/ApproachTag), one goal at a time. The
goal is driven from the estimate callback and completed there: the execute callback only
awaits a future, so it never blocks an executor. Every window's plan is published as a
nav_msgs/Path on ``rfid/plan``.

The approach fails safe (:mod:`rfid_mpc_planner.watchdog` decides): when the estimate
publisher loses its liveliness (``estimate_lease``), when no usable estimate arrives for
``estimate_timeout`` (a timer on the node's clock), or when a node named in
``fault_statuses`` reports ERROR on /diagnostics, the planner commands STOP with the reason
and holds; the approach (and its goal) stays active and resumes from the first scan that
started after the STOP once every fault has cleared, or aborts after ``fault_budget``. An
exception in any callback commands STOP and ends the approach with the reason. The commands
offer AUTOMATIC liveliness (``liveliness_lease``) so that the base stops by itself when this
node dies.
"""

from __future__ import annotations

import math
import sys
import threading
import traceback

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.task import Future
from rclpy.time import Time

from rfid_interfaces.action import ApproachTag
from rfid_interfaces.msg import MotionCommand, TargetEstimate
from rfid_mpc_planner.approach import (
    Approach,
    ApproachSettings,
    ARRIVED,
    check_estimate,
    check_stop_radius,
    Estimate,
    plan_poses,
)
from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.mpc import Plan
from rfid_mpc_planner.search import SearchConfig, SearchPolicy
from rfid_mpc_planner.watchdog import ABORT, RESUME, STATUS, STOP, Watchdog, WatchdogConfig
from rfid_ros.health import ERROR, Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters
from rfid_ros.qos import liveliness_qos

PARAMS = (
    Param('mode', 'active',
          'paper: split fixed by alpha, headings optimised; free: distances and headings '
          'optimised within the limits; robust: first window chosen over the estimate spread; '
          'active: while the estimate is vague the first window puts a read range of the '
          'reader on it (probe_edges), then drives to the stand-off.',
          choices=('paper', 'free', 'robust', 'active')),
    Param('alpha', 0.5, 'Share of the distance the first window travels (paper mode).', 0.0, 1.0),
    Param('eps', 0.30, 'Stop radius: the approach ends once the tag is closer (m).', 0.01, 10.0),
    Param('standoff', 0.15, 'Distance short of the tag the plan aims at (m), < eps.', 0.0, 10.0),
    Param('horizon', 2, 'Number of control windows planned.', 2, 10),
    Param('w_theta', (1.0, 1.0), 'Heading-error weight per window.', 0.0, 1e6),
    Param('w_r', (0.0, 1.0), 'Distance weight per window.', 0.0, 1e6),
    Param('window', 10.0, 'Duration of one control window (s).', 0.1, 600.0),
    Param('max_speed', 0.2, 'Top speed the planner may use (m/s; free and robust modes).',
          0.001, 5.0),
    Param('max_turn', math.pi, 'Largest turn of one window (rad).', 0.01, math.pi),
    Param('min_distance', 0.10, 'Never plan to end closer than this to the estimate (m).',
          0.0, 10.0),
    Param('scenario_sigma', 1.0,
          'robust mode: how many stddevs of range and bearing its scenarios reach.', 0.0, 5.0),
    Param('probe_edges', (1.0, 2.0, 3.0, 4.0),
          "active mode: the reader's read ranges straight ahead (m, ascending), one per "
          'intensity.', 0.01, 100.0),
    Param('probe_sharp', 0.06,
          'active mode: range stddev (m) below which the estimate is sharp and no probe is made.',
          0.0, 10.0),
    Param('probe_inner_sharp', 0.15,
          'active mode: range stddev (m) the estimate needs before the innermost read range is '
          'crossed while an outer one is in reach.', 0.0, 10.0),
    Param('arrival_confidence', 0.5,
          'Arrived once range + this many range stddevs is inside eps (0: range alone).',
          0.0, 10.0),
    Param('safety_sigma', 1.0,
          'Never drive further than range - safety_sigma * range_stddev - min_distance: the '
          'near edge of the estimate stays min_distance away (0: trust the estimate alone).',
          0.0, 10.0),
    Param('use_range_lower', False,
          "Also never drive further than the estimate's range_lower - min_distance (where "
          'that leaves room outside eps; else at most creep).'),
    Param('creep', 0.1,
          'use_range_lower: the longest window (m) when the lower bound leaves no room.',
          0.0, 10.0),
    Param('min_step', 0.01,
          'Inside eps, a final step shorter than this (m) counts as arrived.', 0.0, 1.0),
    Param('max_estimate_age', 5.0, 'Estimates older than this are ignored (s).', 0.01, 600.0),
    Param('estimate_timeout', 15.0,
          'An approach with no usable estimate for this long (s) is stopped and held until '
          'estimates arrive again; longer than a window plus a scan.', 0.01, 3600.0),
    Param('fault_budget', 60.0,
          'An approach held by faults (estimates lost or stale, a watched node at ERROR) for '
          'longer than this (s) is aborted.', 0.01, 1e6),
    Param('fault_statuses', ('rfid_localizer: localizer', 'rfid_reader: reader'),
          '/diagnostics status names whose ERROR level stops and holds the approach.'),
    Param('liveliness_lease', 0.5,
          'Liveliness lease offered on cmd_motion (AUTOMATIC, s of wall clock); shorter than '
          'the lease the base requests. 0: none offered.', 0.0, 3600.0, read_only=True),
    Param('estimate_lease', 1.0,
          'Liveliness lease requested on rfid/estimate (s of wall clock): its publisher is '
          'lost after this long without a sign of life, and must offer a shorter lease to be '
          'heard at all. 0: liveliness not watched.', 0.0, 3600.0, read_only=True),
    Param('search.leg', 0.5,
          'First leg of the search spiral when the tag is not seen (m); legs grow by this '
          'every second leg.', 0.01, 10.0),
    Param('search.max_legs', 6, 'Search legs before the search gives up.', 0, 100),
    Param('search.max_steps', 20, 'Search commands before the search gives up.', 0, 1000),
    Param('search.max_travel', 4.0, 'Distance the search may drive before giving up (m).',
          0.0, 100.0),
    Param('autostart', True, 'Approach whatever the localizer reports, without a goal.'),
    Param('frame_id', 'base_link', 'Frame of the commands (the robot base).'),
)

CANCELLED = 'cancelled'
# How often a cancelled goal is checked for completion (s, steady clock).
_CANCEL_POLL = 0.05
# How often the watchdog checks the estimate timeout and the fault budget (s, node clock).
_WATCH_PERIOD = 0.5


def _config(values) -> MpcConfig:
    return MpcConfig(mode=values['mode'], alpha=values['alpha'], eps=values['eps'],
                     standoff=values['standoff'], horizon=values['horizon'],
                     w_theta=tuple(values['w_theta']), w_r=tuple(values['w_r']),
                     window=values['window'], max_speed=values['max_speed'],
                     max_turn=values['max_turn'], min_distance=values['min_distance'],
                     scenario_sigma=values['scenario_sigma'],
                     probe_edges=tuple(values['probe_edges']), probe_sharp=values['probe_sharp'],
                     probe_inner_sharp=values['probe_inner_sharp'])


def _settings(values) -> ApproachSettings:
    return ApproachSettings(arrival_confidence=values['arrival_confidence'],
                            safety_sigma=values['safety_sigma'], min_step=values['min_step'],
                            use_range_lower=values['use_range_lower'], creep=values['creep'])


def _search_config(values) -> SearchConfig:
    return SearchConfig(leg=values['search.leg'], max_legs=values['search.max_legs'],
                        max_steps=values['search.max_steps'],
                        max_travel=values['search.max_travel'])


def _watchdog_config(values) -> WatchdogConfig:
    return WatchdogConfig(estimate_timeout=values['estimate_timeout'],
                          fault_budget=values['fault_budget'])


def _check(values) -> str | None:
    try:
        _config(values)
        _settings(values)
        _search_config(values)
        _watchdog_config(values)
    except ValueError as err:
        return str(err)
    if values['estimate_timeout'] <= values['window']:
        return (f'estimate_timeout ({values["estimate_timeout"]}) must be longer than the '
                f'window ({values["window"]}): no estimate arrives while the robot moves')
    return None


def _is_error(status: DiagnosticStatus) -> bool:
    level = status.level
    value = level[0] if isinstance(level, (bytes, bytearray)) and level else level
    return isinstance(value, int) and value == ERROR[0]


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _estimate(msg: TargetEstimate) -> Estimate:
    return Estimate(found=bool(msg.found), range=msg.range, bearing=msg.bearing,
                    range_stddev=msg.range_stddev, bearing_stddev=msg.bearing_stddev,
                    range_lower=msg.range_lower)


class PlannerNode(Node):
    """Receding-horizon approach: plan from each fresh estimate, apply the first window."""

    def __init__(self, **kwargs) -> None:
        super().__init__('rfid_planner', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=_check, on_change=self._on_params)
        self.config = _config(self.params.values)
        self.settings = _settings(self.params.values)
        self.approach = Approach(SearchPolicy(_search_config(self.params.values)))
        self.watchdog = Watchdog(_watchdog_config(self.params.values))
        self.health = Health(self, 'planner', 'rfid_mpc_planner', status=self._status)
        self._lock = threading.RLock()
        self.active = bool(self.params['autostart'])
        self.windows = 0
        self.outcome = ''
        self._eps: float | None = None
        self._ready_at = self._now()
        self._started = self._now()
        self._last_estimate = TargetEstimate()
        # The action goal being executed: its handle, the future its execute callback awaits,
        # whether a cancel was accepted; _busy is set from acceptance to the result.
        self._goal = None
        self._goal_done: Future | None = None
        self._cancelling = False
        self._busy = False
        self._pub = self.create_publisher(MotionCommand, 'cmd_motion',
                                          liveliness_qos(self.params['liveliness_lease']))
        self._plan_pub = self.create_publisher(Path, 'rfid/plan', 10)
        events = SubscriptionEventCallbacks(
            liveliness=self._guarded(self._on_estimate_liveliness))
        self.create_subscription(TargetEstimate, 'rfid/estimate',
                                 self._guarded(self._on_estimate),
                                 liveliness_qos(self.params['estimate_lease']),
                                 event_callbacks=events)
        self.create_subscription(DiagnosticArray, '/diagnostics',
                                 self._guarded(self._on_diagnostics), 50)
        self.create_timer(_WATCH_PERIOD, self._guarded(self._watch))
        if self.active:
            self._act(self.watchdog.start(self._clock_time()))
        group = ReentrantCallbackGroup()
        self._action = ActionServer(self, ApproachTag, 'approach_tag',
                                    execute_callback=self._execute,
                                    goal_callback=self._on_goal,
                                    cancel_callback=self._on_cancel,
                                    callback_group=group)
        self.create_timer(_CANCEL_POLL, self._complete_cancel, callback_group=group,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_params(self, values) -> None:
        with self._lock:
            self.config = _config(values)
            self.settings = _settings(values)
            search = _search_config(values)
            if search != self.approach.search.config:
                self.approach = Approach(SearchPolicy(search))
            self.watchdog.config = _watchdog_config(values)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _clock_time(self) -> float | None:
        """The node's time, None while simulated time is not set yet."""
        now = self._now()
        return now if now > 0.0 else None

    def _status(self) -> tuple[bytes, str]:
        if self.watchdog.holding:
            return WARN, f'holding: {self.watchdog.reason}'
        if self.outcome and self.outcome != ARRIVED:
            return WARN, self.outcome
        if self.outcome:
            return OK, f'arrived after {self.windows} windows'
        return OK, f'approaching, window {self.windows}' if self.active else 'idle'

    # --- the approach, driven by the estimates ---------------------------------------------

    def _begin(self, eps: float | None) -> None:
        self.active = True
        self.windows = 0
        self.outcome = ''
        self._eps = eps
        self._started = self._now()
        self._last_estimate = TargetEstimate()
        self.approach.reset()
        self._act(self.watchdog.start(self._clock_time()))

    def _finish(self, success: bool, reason: str) -> None:
        self.active = False
        self.outcome = reason
        self.watchdog.end()
        if self._goal_done is not None and not self._goal_done.done():
            self._goal_done.set_result((success, reason))

    # --- faults: the watchdog's inputs and actions -----------------------------------------

    def _guarded(self, callback):
        """``callback``, but an exception in it commands STOP and ends the approach instead
        of ending the node's spin with the robot still executing its last window."""
        def run(*args):
            try:
                return callback(*args)
            except Exception as err:  # any failure must end in a STOP
                self._on_callback_error(callback.__name__, err)
                return None
        return run

    def _on_callback_error(self, name: str, err: Exception) -> None:
        reason = f'approach failed: planner error in {name}: {type(err).__name__}: {err}'
        self.get_logger().error(f'{reason}\n{traceback.format_exc()}')
        self.health.problem('callback_errors', reason)
        with self._lock:
            self.stop(reason)
            if self.active:
                self._finish(False, reason)

    def _act(self, action) -> None:
        if action.kind == STOP:
            self.health.problem('holds', action.reason)
            self.stop(action.reason)
        elif action.kind == RESUME:
            self.health.count('resumes')
            self.get_logger().info(f'approach resumes: {action.reason}')
        elif action.kind == ABORT:
            self.health.problem('fault_aborts', action.reason)
            self.stop(action.reason)
            self._finish(False, action.reason)

    def _on_estimate_liveliness(self, info) -> None:
        with self._lock:
            now = self._now()
            if info.alive_count == 0 and info.alive_count_change < 0:
                self.health.problem('estimate_writers_lost',
                                    'the estimate publisher lost its liveliness')
                self._act(self.watchdog.writer(False, now))
            elif info.alive_count > 0 and info.alive_count_change > 0:
                self._act(self.watchdog.writer(True, now))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        watched = self.params['fault_statuses']
        with self._lock:
            for status in msg.status:
                if status.name not in watched:
                    continue
                error = _is_error(status)
                if error and STATUS + status.name not in self.watchdog.faults:
                    self.health.problem('fault_statuses', f'{status.name} reports ERROR: '
                                        f'{status.message}')
                self._act(self.watchdog.status(status.name, error, self._now()))

    def _watch(self) -> None:
        now = self._clock_time()
        if now is None:
            return
        with self._lock:
            if self.active and not self._cancelling:
                self._act(self.watchdog.tick(now))

    # --- the estimates ---------------------------------------------------------------------

    def _on_estimate(self, msg: TargetEstimate) -> None:
        estimate = _estimate(msg)
        reason = check_estimate(estimate)
        if reason:
            self.health.problem('bad_estimates', f'estimate ignored: {reason}')
            return
        with self._lock:
            now = self._now()
            if now - _seconds(msg.header.stamp) > self.params['max_estimate_age']:
                self.health.problem('stale_estimates', 'estimate too old, ignored')
                return
            self._act(self.watchdog.estimate(now))
            if not self.active or self._cancelling:
                return
            if self.watchdog.holding:
                self.health.count('estimates_while_holding')
                return
            if _seconds(msg.scan_start) < self._ready_at - 1e-6:
                # Taken before or during the last window, or before a STOP: the robot was (or
                # may have been) moving.
                self.health.count('scans_before_window_end')
                return
            self._last_estimate = msg
            decision = self.approach.decide(estimate, self.config, self.settings, self._eps)
            if decision.stop:
                self._end(decision, msg)
                return
            if decision.search:
                self.health.problem('not_found', f'scan {msg.scan_id}: the tag answered '
                                    f'nothing; {decision.detail}')
            if decision.clamped:
                self.health.count('clamped_windows')
            self._move(decision.plan, msg)

    def _end(self, decision, msg: TargetEstimate) -> None:
        self.stop(decision.reason, msg.scan_id)
        if decision.success:
            self.get_logger().info(f'arrived after {self.windows} windows (estimated range '
                                   f'{msg.range:.3f} +- {msg.range_stddev:.3f} m)')
        elif decision.reason.startswith('planning failed'):
            self.health.problem('planning_failures', decision.reason)
        else:
            self.get_logger().warn(f'approach failed: {decision.reason}'
                                   + (f' ({decision.detail})' if decision.detail else ''))
        self._finish(decision.success, decision.reason)

    def _command(self, mode: int, scan_id: int, reason: str = '') -> MotionCommand:
        cmd = MotionCommand()
        cmd.header.stamp = Time(nanoseconds=int(self._now() * 1e9)).to_msg()
        cmd.header.frame_id = self.params['frame_id']
        cmd.mode = mode
        cmd.scan_id = scan_id
        cmd.reason = reason
        return cmd

    def _move(self, p: Plan, msg: TargetEstimate) -> None:
        cmd = self._command(MotionCommand.MOVE, msg.scan_id)
        cmd.heading = p.headings[0]
        cmd.distance = p.distances[0]
        cmd.duration = float(self.config.window)
        cmd.next_heading = p.headings[1] if len(p.headings) > 1 else 0.0
        cmd.next_distance = p.distances[1] if len(p.distances) > 1 else 0.0
        cmd.cost = p.cost
        self.windows += 1
        self._ready_at = self._now() + cmd.duration
        self.health.count('move_commands')
        self._pub.publish(cmd)
        self._publish_plan(p, cmd)
        if self._goal is not None:
            self._goal.publish_feedback(ApproachTag.Feedback(window=self.windows, estimate=msg,
                                                             command=cmd))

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

    def stop(self, reason: str, scan_id: int = 0) -> None:
        """Command STOP now."""
        with self._lock:
            self.health.count('stop_commands')
            # The base stops at once: a scan that starts from now on sees it standing.
            self._ready_at = min(self._ready_at, self._now())
            self._pub.publish(self._command(MotionCommand.STOP, scan_id, reason))

    def on_shutdown(self) -> None:
        """A planner that goes away leaves the robot stopped."""
        with self._lock:
            self.active = False
            self.stop('planner shutdown')

    def destroy_node(self) -> None:
        # The action server first: left to the node, its pending take fails on a destroyed
        # handle and the failure is reported as never retrieved.
        self._action.destroy()
        super().destroy_node()

    # --- the approach_tag action -----------------------------------------------------------

    def _on_goal(self, goal: ApproachTag.Goal) -> GoalResponse:
        with self._lock:
            if self._busy:
                self.get_logger().warn(f'approach goal (epc {goal.epc!r}) rejected: another '
                                       'approach goal is active; cancel it first')
                self.health.count('goals_rejected')
                return GoalResponse.REJECT
            reason = check_stop_radius(goal.stop_radius, self.config)
            if reason:
                self.get_logger().warn(f'approach goal rejected: {reason}')
                self.health.count('goals_rejected')
                return GoalResponse.REJECT
            self._busy = True
            return GoalResponse.ACCEPT

    async def _execute(self, goal_handle) -> ApproachTag.Result:
        request = goal_handle.request
        done = Future()
        with self._lock:
            self._goal = goal_handle
            self._goal_done = done
            self._cancelling = False
            self._begin(request.stop_radius if request.stop_radius > 0.0 else None)
            self.health.count('goals_accepted')
            self.get_logger().info(
                f'approach goal accepted (epc {request.epc or "any"}, stop radius '
                f'{self._eps if self._eps is not None else self.config.eps} m)')
        success, reason = await done
        with self._lock:
            result = ApproachTag.Result(success=success, windows=self.windows,
                                        elapsed=max(0.0, self._now() - self._started),
                                        final_estimate=self._last_estimate,
                                        reason='' if success else reason)
            if reason == CANCELLED:
                goal_handle.canceled()
            elif success:
                goal_handle.succeed()
            else:
                goal_handle.abort()
            self._goal = None
            self._goal_done = None
            self._cancelling = False
            self._busy = False
            self._eps = None
        return result

    def _on_cancel(self, goal_handle) -> CancelResponse:
        with self._lock:
            if goal_handle is not self._goal or self._goal_done is None:
                return CancelResponse.REJECT
            self._cancelling = True
            self.stop(CANCELLED)
            self.get_logger().info('approach goal cancelled: robot stopped')
            return CancelResponse.ACCEPT

    def _complete_cancel(self) -> None:
        # The goal may only end as canceled once the server has moved it to CANCELING.
        with self._lock:
            if self._cancelling and self._goal is not None and self._goal.is_cancel_requested:
                self._cancelling = False
                self._finish(False, CANCELLED)


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_mpc_planner planner_node`."""
    return run_node(PlannerNode, 'planner_node', args)


if __name__ == '__main__':
    sys.exit(main())
