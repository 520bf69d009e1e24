"""planner_node: target estimates in, the first window's (heading, distance) command out.

One command per control window: after a MOVE the planner waits for a scan that started once
the window was over (the robot stood still for the whole scan), plans from it and commands
again; inside the stop circle it commands STOP and the approach is over.
"""

from __future__ import annotations

import math
import sys

from rclpy.node import Node
from rclpy.time import Time

from rfid_core.ros.health import Health, OK, WARN
from rfid_core.ros.main import run_node
from rfid_core.ros.params import Param, Parameters
from rfid_interfaces.msg import MotionCommand, TargetEstimate
from rfid_mpc_planner.mpc import MpcConfig, Plan, plan

PARAMS = (
    Param('mode', 'paper',
          'paper: split fixed by alpha, headings optimised; free: distances and headings '
          'optimised within the limits; robust: first window chosen over the estimate spread.',
          choices=('paper', 'free', 'robust')),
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
    Param('arrival_confidence', 0.5,
          'Arrived once range + this many range stddevs is inside eps (0: range alone).',
          0.0, 10.0),
    Param('safety_sigma', 1.0,
          'Never drive further than range - safety_sigma * range_stddev - min_distance: the '
          'near edge of the estimate stays min_distance away (0: trust the estimate alone).',
          0.0, 10.0),
    Param('min_step', 0.01,
          'Inside eps, a final step shorter than this (m) counts as arrived.', 0.0, 1.0),
    Param('max_estimate_age', 5.0, 'Estimates older than this are ignored (s).', 0.01, 600.0),
    Param('autostart', True, 'Approach whatever the localizer reports, without a goal.'),
    Param('frame_id', 'base_link', 'Frame of the commands (the robot base).'),
)


def _config(values) -> MpcConfig:
    return MpcConfig(mode=values['mode'], alpha=values['alpha'], eps=values['eps'],
                     standoff=values['standoff'], horizon=values['horizon'],
                     w_theta=tuple(values['w_theta']), w_r=tuple(values['w_r']),
                     window=values['window'], max_speed=values['max_speed'],
                     max_turn=values['max_turn'], min_distance=values['min_distance'])


def _check(values) -> str | None:
    try:
        _config(values)
    except ValueError as err:
        return str(err)
    return None


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class PlannerNode(Node):
    """Receding-horizon approach: plan from each fresh estimate, apply the first window."""

    def __init__(self, **kwargs) -> None:
        super().__init__('rfid_planner', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=_check,
                                 on_change=lambda v: setattr(self, 'config', _config(v)))
        self.config = _config(self.params.values)
        self.health = Health(self, 'planner', 'rfid_mpc_planner', status=self._status)
        self.active = bool(self.params['autostart'])
        self.windows = 0
        self.outcome = ''
        self._ready_at = self._now()
        self._pub = self.create_publisher(MotionCommand, 'cmd_motion', 10)
        self.create_subscription(TargetEstimate, 'rfid/estimate', self._on_estimate, 10)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _status(self) -> tuple[bytes, str]:
        if self.outcome and self.outcome != 'arrived':
            return WARN, self.outcome
        if self.outcome:
            return OK, f'arrived after {self.windows} windows'
        return OK, f'approaching, window {self.windows}' if self.active else 'idle'

    def _valid(self, msg: TargetEstimate) -> str | None:
        numbers = (msg.range, msg.bearing, msg.range_stddev, msg.bearing_stddev)
        if msg.found and not all(math.isfinite(v) for v in numbers):
            return 'non-finite estimate'
        if msg.found and (msg.range < 0.0 or msg.range_stddev < 0.0 or msg.bearing_stddev < 0.0):
            return 'negative range or stddev'
        if msg.found and abs(msg.bearing) > math.pi + 1e-6:
            return 'bearing outside [-pi, pi]'
        return None

    def _on_estimate(self, msg: TargetEstimate) -> None:
        reason = self._valid(msg)
        if reason:
            self.health.problem('bad_estimates', f'estimate ignored: {reason}')
            return
        if not self.active:
            return
        now = self._now()
        if _seconds(msg.scan_start) < self._ready_at - 1e-6:
            # Taken before or during the last window: the robot was (or may have been) moving.
            self.health.count('scans_before_window_end')
            return
        if now - _seconds(msg.header.stamp) > self.params['max_estimate_age']:
            self.health.problem('stale_estimates', 'estimate too old, ignored')
            return
        if not msg.found:
            self.health.problem('not_found', f'scan {msg.scan_id}: the tag answered nothing')
            self.stop('tag not found', msg.scan_id)
            return
        cfg = self.config
        confident = msg.range + self.params['arrival_confidence'] * msg.range_stddev < cfg.eps
        safe = max(0.0, msg.range - self.params['safety_sigma'] * msg.range_stddev
                   - cfg.min_distance)
        # Inside eps but not sure of it yet: step straight at the estimate, toward the
        # stand-off, by the first-window share (the MPC's cost is flat inside eps).
        final_step = min(safe, cfg.alpha * max(0.0, msg.range - cfg.standoff)) \
            if msg.range < cfg.eps else math.inf
        if confident or final_step < self.params['min_step']:
            self.outcome = 'arrived'
            self.active = False
            self.stop('arrived', msg.scan_id)
            self.get_logger().info(f'arrived after {self.windows} windows (estimated range '
                                   f'{msg.range:.3f} +- {msg.range_stddev:.3f} m)')
            return
        try:
            if math.isfinite(final_step):
                p = Plan((msg.bearing, 0.0), (final_step, 0.0), 0.0,
                         ((msg.range - final_step, 0.0), (msg.range - final_step, 0.0)), False)
            else:
                p = plan(msg.range, msg.bearing, cfg, msg.range_stddev, msg.bearing_stddev)
        except ValueError as err:
            self.health.problem('planning_failures', f'planning failed: {err}')
            self.stop(f'planning failed: {err}', msg.scan_id)
            return
        if p.distances[0] > safe:
            # A vague estimate: go no further than its near edge allows, then look again.
            self.health.count('clamped_windows')
            p = Plan(p.headings, (safe,) + tuple(p.distances[1:]), p.cost, p.predicted, False)
        self._move(p, msg.scan_id)

    def _command(self, mode: int, scan_id: int, reason: str = '') -> MotionCommand:
        cmd = MotionCommand()
        cmd.header.stamp = Time(nanoseconds=int(self._now() * 1e9)).to_msg()
        cmd.header.frame_id = self.params['frame_id']
        cmd.mode = mode
        cmd.scan_id = scan_id
        cmd.reason = reason
        return cmd

    def _move(self, p, scan_id: int) -> None:
        values = (p.headings[0], p.distances[0], p.cost)
        if not all(math.isfinite(v) for v in values) or p.distances[0] < 0.0:
            self.health.problem('planning_failures', f'unsafe plan refused: {values}')
            self.stop('planner produced an unsafe plan', scan_id)
            return
        cmd = self._command(MotionCommand.MOVE, scan_id)
        cmd.heading = float(max(-math.pi, min(math.pi, p.headings[0])))
        cmd.distance = float(p.distances[0])
        cmd.duration = float(self.config.window)
        cmd.next_heading = float(p.headings[1]) if len(p.headings) > 1 else 0.0
        cmd.next_distance = float(p.distances[1]) if len(p.distances) > 1 else 0.0
        cmd.cost = float(p.cost)
        self.windows += 1
        self._ready_at = self._now() + cmd.duration
        self.health.count('move_commands')
        self._pub.publish(cmd)

    def stop(self, reason: str, scan_id: int = 0) -> None:
        """Command STOP now."""
        self.health.count('stop_commands')
        self._pub.publish(self._command(MotionCommand.STOP, scan_id, reason))

    def on_shutdown(self) -> None:
        """A planner that goes away leaves the robot stopped."""
        self.stop('planner shutdown')


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_mpc_planner planner_node`."""
    return run_node(PlannerNode, 'planner_node', args)


if __name__ == '__main__':
    sys.exit(main())
