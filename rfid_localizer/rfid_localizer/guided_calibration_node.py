"""guided_calibration: the calibration a user can do, as a node.

Put one tag ``tag_distance`` m straight ahead of the antenna (measured), start the reader
and the motion executor (the robot file's nodes without the planner and the localizer:
``scripts/guided_calibration.py``), and run this node. It drives the procedure of
:class:`rfid_core.guided_calibration.Procedure` through the executor's interface (MotionCommand
on ``cmd_motion``, as the planner does, so the executor stays the one owner of the base):
toward the tag station by station, turning in place through the headings, and waits at each
heading for one complete scan of the reader (every level at every scan angle, ``rfid/reads``).
Where the tag was at each read comes from odometry only (``odom``), from the pose at the
start. At the end it fits the reads (:func:`rfid_core.guided_calibration.fit`), writes the
calibration file ``output`` and exits 0; a procedure that cannot pin the model (a level
read beyond the furthest station, the tag never heard) exits 2 with the reason and writes
nothing. A move the executor aborts or refuses (odometry it judged stale for a moment) goes
again once the base stands still after the report, computed from where odometry says the
robot is (twice at most per move); one it refuses or aborts again, no odometry for
``odom_timeout`` or no complete scan within ``scan_timeout`` stops the base and ends the run
(exit 1).

``pointing`` must be the reader's: with ``base`` the reader turns the robot to each scan angle
and back (the reads' angles are in the scan's frame), with ``pan`` a pan unit turns the
antenna, with ``none`` the antenna is fixed and the scan's angles are labels only.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from pathlib import Path
import sys
from typing import Any

from nav_msgs.msg import Odometry
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from rfid_core import guided_calibration as gc
from rfid_core.kinematics import Pose2D
from rfid_interfaces.msg import MotionCommand, MotionResult, RfidRead
from rfid_ros import convert
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters
from rfid_ros.qos import liveliness_qos, odom_qos
from rfid_ros.sensor_params import check_sensor, sensor_model_from, SENSOR_PARAMS

EXIT_DONE, EXIT_FAILED, EXIT_REFUSED = 0, 1, 2
_PERIOD = 0.1
_ASSERTS_PER_LEASE = 4
POINTINGS = ('base', 'pan', 'ports', 'none')
MOVE_RETRIES = 2  # a move the executor refused or aborted goes again this often
# A retried move waits for odometry taken after the report with the base standing still
# (below STILL_SPEED, m/s and rad/s), or RETRY_WAIT s (wall clock) for a base that never
# reads still or stamps on a clock of its own.
STILL_SPEED = 0.005
RETRY_WAIT = 2.0

PARAMS = (
    Param('output', '', 'The calibration file to write (YAML; must not be empty).'),
    Param('tag_distance', 4.0, 'The tag straight ahead of the antenna at the start (m, '
          'measured): the first station.', 0.2, 20.0),
    Param('closest', 0.12, 'The last station: the tag this far from the antenna (m).',
          0.05, 20.0),
    Param('n_stations', 16, 'Stations from tag_distance to closest, even in log distance.',
          2, 100),
    Param('headings', (0.0, -0.5, 0.5, -1.2, 1.2),
          'Headings scanned at each station (rad, CCW from the line to the tag).',
          -math.pi, math.pi),
    Param('pointing', 'base', "How the reader points its antenna (the reader's pointing).",
          choices=POINTINGS),
    Param('antenna.x', 0.0, 'The antenna ahead of base_link (m).', -5.0, 5.0),
    Param('antenna.y', 0.0, 'The antenna left of base_link (m).', -5.0, 5.0),
    Param('antenna.yaw', 0.0, 'Where the antenna looks on the base (rad, CCW).',
          -math.pi, math.pi),
    Param('window', 15.0, 'Duration of each move (s): the executor completes it within.',
          1.0, 120.0),
    Param('scan_timeout', 120.0, 'No complete scan this long after a move ends the run (s).',
          1.0, 3600.0),
    Param('odom_timeout', 2.0, 'No odometry for this long ends the run (s, wall clock).',
          0.05, 60.0),
    Param('liveliness_lease', 0.5, 'Liveliness lease offered on cmd_motion (s, wall clock; '
          'the executor stops a commander that stops asserting it).', 0.0, 60.0),
    *SENSOR_PARAMS,
)


def _check(values: Mapping[str, Any]) -> str | None:
    problem = check_sensor(values)
    if problem:
        return problem
    if not str(values['output']).strip():
        return 'output: the calibration file to write must be given'
    try:
        procedure_of(values)
    except ValueError as err:
        return f'procedure: {err}'
    return None


def procedure_of(values: Mapping[str, Any]) -> gc.Procedure:
    """The procedure the parameters name; ValueError with the reason."""
    return gc.Procedure(tag_distance=float(values['tag_distance']),
                        closest=float(values['closest']),
                        n_stations=int(values['n_stations']),
                        headings=tuple(float(h) for h in values['headings']))


class GuidedCalibrationNode(Node):
    """Drive the procedure, collect its scans, fit and write the calibration."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('rfid_guided_calibration', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=_check)
        p = self.params.values
        self.procedure = procedure_of(p)
        self.plan = sensor_model_from(p).plan
        self.mount = (float(p['antenna.x']), float(p['antenna.y']), float(p['antenna.yaw']))
        self.steps = self.procedure.steps()
        self.step = 0
        self.log = gc.ReadLog(self.plan.intensities_db)
        self.exit_code: int | None = None
        self.message = ''
        self.result: gc.GuidedFit | None = None
        self._pose: Pose2D | None = None
        self._pose_time = -math.inf
        self._odom_stamp = -math.inf
        self._still = False
        # a retried step goes on odometry stamped after the report (s, the nodes' clock), or
        # on any newer than at the report (s, steady) once RETRY_WAIT is over
        self._resend_after = -math.inf
        self._resend_at = -math.inf
        self._steady_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self._tag: tuple[float, float] | None = None
        self._state = 'start'
        self._since = 0.0        # when the current move was sent / the scan may begin
        self._command_stamp = None
        self._retries = 0
        self._scans: dict[int, dict[int, RfidRead]] = {}
        self.scans_used = 0
        self.ignored_reads = 0
        lease = float(p['liveliness_lease'])
        self._pub = self.create_publisher(MotionCommand, 'cmd_motion',
                                          liveliness_qos(lease, manual=True))
        self.create_subscription(Odometry, 'odom', self._on_odom, odom_qos())
        self.create_subscription(RfidRead, 'rfid/reads', self._on_read, 200)
        self.create_subscription(MotionResult, 'motion_result', self._on_result, 10)
        self.create_timer(_PERIOD, self._tick)
        if lease > 0.0:
            self.create_timer(lease / _ASSERTS_PER_LEASE, self._pub.assert_liveliness,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'guided calibration: tag {self.procedure.tag_distance:.2f} m ahead, '
            f'{len(self.procedure.stations)} stations to {self.procedure.stations[-1]:.2f} m, '
            f'{len(self.procedure.headings)} headings each ({self.procedure.n_scans()} scans); '
            f'writing {p["output"]}')

    def _now(self) -> float:
        return convert.clock_seconds(self.get_clock())

    def _steady(self) -> float:
        # the odometry's age on the wall clock: a simulation's clock runs with the base
        return convert.clock_seconds(self._steady_clock)

    # --- inputs ---

    def _on_odom(self, msg: Odometry) -> None:
        pose = convert.pose2d(msg.pose.pose)
        if pose is None:
            self.get_logger().warn('non-finite odometry ignored', throttle_duration_sec=5.0)
            return
        self._pose, self._pose_time = pose, self._steady()
        t = msg.twist.twist
        self._still = all(abs(v) <= STILL_SPEED for v in (t.linear.x, t.linear.y, t.angular.z))
        self._odom_stamp = convert.seconds(msg.header.stamp)

    def _on_read(self, msg: RfidRead) -> None:
        if self._state != 'scanning':
            return
        if convert.seconds(msg.header.stamp) < self._since or msg.count != self.plan.n_reads:
            self.ignored_reads += 1
            return
        scan = self._scans.setdefault(int(msg.scan_id), {})
        scan[int(msg.index)] = msg
        if len(scan) == self.plan.n_reads:
            reads = list(scan.values())
            self._scans.clear()
            if all(r.status == RfidRead.STATUS_OK for r in reads):
                self._take(reads)

    def _on_result(self, msg: MotionResult) -> None:
        if self._state != 'moving' or self._command_stamp is None \
                or msg.command_stamp != self._command_stamp:
            return
        if msg.status == MotionResult.STATUS_DONE:
            self._next()
            return
        why = f'the executor ended move {self.step} ({msg.message or msg.status})'
        if msg.status not in (MotionResult.STATUS_ABORTED, MotionResult.STATUS_REFUSED) \
                or self._retries >= MOVE_RETRIES:
            self._fail(why)
            return
        # A refusal (odometry the executor judged stale: a moment's delay on a loaded
        # machine) or a stall under way (its safety stop): the step again, from where the
        # base came to rest after the report (a base decelerating after its stop turns on).
        # A command refused for good is refused again.
        self._retries += 1
        self.get_logger().warn(f'{why}: the step again once the base stands still, retry '
                               f'{self._retries} of {MOVE_RETRIES}')
        self._state = 'resend'
        self._resend_after = convert.seconds(msg.header.stamp)
        self._resend_at = self._steady()

    def _resend_ready(self) -> bool:
        if self._odom_stamp > self._resend_after and self._still:
            return True
        return (self._steady() - self._resend_at >= RETRY_WAIT
                and self._pose_time > self._resend_at)

    # --- the procedure ---

    def _take(self, reads: list[RfidRead]) -> None:
        """A complete scan where the robot stands: each read's geometry from odometry."""
        pose = self._pose
        assert pose is not None and self._tag is not None
        kind = self.params['pointing']
        for r in reads:
            angle = float(r.angle)
            if kind == 'base':  # the robot itself turned to the angle and back
                rng, phi = gc.antenna_geometry((pose.x, pose.y, pose.yaw + angle), self._tag,
                                               self.mount)
            else:
                # a pan unit, or an antenna per port, points the read's angle
                pointed = angle if kind in ('pan', 'ports') else 0.0
                rng, phi = gc.antenna_geometry((pose.x, pose.y, pose.yaw), self._tag,
                                               self.mount, pointed)
            if not self.log.add(float(r.intensity_db), rng, phi, bool(r.found),
                                float(r.rssi)):
                self.ignored_reads += 1
        self.scans_used += 1
        heard = sum(bool(r.found) for r in reads)
        self.get_logger().info(f'scan {self.scans_used} of {self.procedure.n_scans()}: tag '
                               f'{rng:.2f} m from the antenna, heard at {heard} of '
                               f'{len(reads)} reads')
        self._next()

    def _next(self) -> None:
        self.step += 1
        self._begin()

    def _begin(self) -> None:
        now = self._now()
        if self.step >= len(self.steps):
            self._finish()
            return
        s = self.steps[self.step]
        if s.kind == 'scan':
            self._state, self._since = 'scanning', now
            self._scans.clear()
            return
        self._retries = 0
        self._send(*self._step_move())

    def _step_move(self) -> tuple[float, float]:
        """(turn, distance) of the current move step from where odometry says the robot is."""
        s = self.steps[self.step]
        heading, distance = float(s.heading), float(s.distance)
        if self._pose is not None and self._tag is not None:
            p = self._pose
            # to the step's heading as odometry measures it, not by the step's turn: a turn
            # that ended long (a base decelerating after an abort) would otherwise stay in
            # every heading after it
            heading = gc.turn_to_face((p.x, p.y, p.yaw), self._tag, float(s.facing),
                                      self.mount)
            if distance > 0.0:
                # to the station as odometry measures it: a base that stops short of each
                # window's distance would otherwise end the procedure short of the tag
                turned = (p.x, p.y, p.yaw + heading)
                r, _ = gc.antenna_geometry(turned, self._tag, self.mount)
                distance = min(max(r - s.station, 0.0), distance + 0.2)
        return heading, distance

    def _send(self, heading: float, distance: float) -> None:
        cmd = MotionCommand(mode=MotionCommand.MOVE, heading=heading, distance=distance,
                            duration=float(self.params['window']),
                            reason='guided calibration')
        cmd.header.stamp = self.get_clock().now().to_msg()
        cmd.header.frame_id = 'base_link'
        self._command_stamp = cmd.header.stamp
        self._state, self._since = 'moving', self._now()
        self._pub.publish(cmd)

    def _tick(self) -> None:
        if self.exit_code is not None:
            return
        now = self._now()
        if self._state == 'start':
            if self._pose is None:
                return
            self._tag = self._pose.to_world(*gc.start_tag_xy(self.procedure.tag_distance,
                                                             self.mount))
            self._begin()
            return
        age = self._steady() - self._pose_time
        if age > float(self.params['odom_timeout']):
            self._fail(f'no odometry for {age:.1f} s')
        elif self._state == 'resend' and self._resend_ready():
            self._send(*self._step_move())
        elif self._state == 'moving' and now - self._since > float(self.params['window']) + 5.0:
            self._fail(f'move {self.step} not reported done within its window')
        elif self._state == 'scanning' and now - self._since > float(self.params['scan_timeout']):
            self._fail(f'no complete scan within {self.params["scan_timeout"]:g} s '
                       f'(at step {self.step} of {len(self.steps)})')

    def _stop(self, outcome: int, reason: str) -> None:
        cmd = MotionCommand(mode=MotionCommand.STOP, outcome=outcome, reason=reason)
        cmd.header.stamp = self.get_clock().now().to_msg()
        cmd.header.frame_id = 'base_link'
        self._pub.publish(cmd)

    def _fail(self, why: str) -> None:
        self._stop(MotionCommand.OUTCOME_FAILED, f'guided calibration: {why}')
        self.get_logger().error(f'guided calibration stopped: {why}')
        self._state, self.message, self.exit_code = 'failed', why, EXIT_FAILED

    def _finish(self) -> None:
        self._state = 'fitting'
        self.get_logger().info(f'{self.scans_used} scans, {len(self.log)} reads: fitting')
        out = str(self.params['output'])
        try:
            result = gc.fit(self.log.reads(), self.plan.angles,
                            {'tag_distance': self.procedure.tag_distance,
                             'stations': [round(v, 4) for v in self.procedure.stations],
                             'headings': list(self.procedure.headings),
                             'pointing': self.params['pointing']})
            gc.write_calibration(out, result)
        except (OSError, ValueError) as err:
            self.get_logger().error(f'no calibration written: {err}')
            self._state, self.message, self.exit_code = 'refused', str(err), EXIT_REFUSED
            return
        self.result = result
        ranges = ', '.join(f'{r:.2f}+-{s:.2f}' for r, s in zip(result.ranges_m,
                                                               result.ranges_stddev_m,
                                                               strict=True))
        rssi = ('no RSSI' if math.isnan(result.rssi_offset_db) else
                f'RSSI {result.rssi_offset_db:.1f} +- {result.rssi_offset_stddev_db:.1f} dBm at '
                f'1 m, {result.rssi_slope_db_per_decade:.0f} dB per decade beyond, '
                + ('no ceiling' if math.isnan(result.rssi_ceiling_dbm) else
                   f'saturated at {result.rssi_ceiling_dbm:.0f} dBm'))
        self.get_logger().info(
            f'wrote {Path(out).resolve()}: read ranges {ranges} m; beam '
            f'{math.degrees(result.hpbw):.0f} +- {math.degrees(result.hpbw_stddev):.0f} deg; '
            f'fade {result.fade_db:.1f} dB; {rssi}')
        self._state, self.exit_code = 'done', EXIT_DONE

    def on_shutdown(self) -> None:
        """Ctrl-C: stop the base if the procedure was still driving it."""
        if self.exit_code is None:
            self._stop(MotionCommand.OUTCOME_CANCELED, 'guided calibration cancelled')


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_localizer guided_calibration`: exit 0 with the file
    written, 1 when the run stopped, 2 when the reads or the parameters were refused."""
    holder: list[GuidedCalibrationNode] = []

    def make() -> GuidedCalibrationNode:
        node = GuidedCalibrationNode()
        holder.append(node)
        # run_node spins until rclpy shuts down: end it when the procedure has
        node.create_timer(_PERIOD, lambda: node.exit_code is not None and rclpy.try_shutdown(
            context=node.context))
        return node

    code = run_node(make, 'guided_calibration', args)
    if code == 0 and holder:
        return holder[0].exit_code if holder[0].exit_code is not None else EXIT_FAILED
    return code


if __name__ == '__main__':
    sys.exit(main())
