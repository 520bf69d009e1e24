"""localizer_node: assembles scans from ``rfid/reads`` and publishes ``rfid/estimate``."""

from __future__ import annotations

from collections.abc import Mapping
import math
import sys
from typing import Any

from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.time import Time
from visualization_msgs.msg import MarkerArray

from rfid_core.kinematics import Pose2D, yaw_from_quaternion
from rfid_interfaces.msg import RfidRead, TargetEstimate
from rfid_localizer.assembler import Read, ScanAssembler
from rfid_localizer.codebook import Codebook
from rfid_localizer.estimators import Estimate, make_estimator
from rfid_localizer.fusion import FusionConfig
from rfid_localizer.markers import cell_markers, estimate_markers
from rfid_localizer.odom_history import OdomHistory
from rfid_ros.health import Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters
from rfid_ros.qos import liveliness_qos
from rfid_ros.sensor_params import check_sensor, sensor_model_from, SENSOR_PARAMS

FUSION = 'fusion.'
MAX_BELIEF_CELLS = 1_000_000  # the most TagBelief accepts

PARAMS = (
    Param('method', 'fused',
          'Estimator: grid (the paper: cell nominal point), ml (single-scan maximum '
          'likelihood) or fused (recursive Bayes across scans).',
          choices=('grid', 'ml', 'fused')),
    Param('lower_quantile', 0.02,
          "Share of the belief allowed nearer than an estimate's range_lower.", 0.0, 0.49),
    Param('frame_id', 'base_link', 'Frame of the estimates (the robot base).'),
    Param('scan_timeout', 5.0, 'A scan with no new read for this long is dropped (s).',
          0.01, 600.0),
    Param('odom_wait', 5.0,
          'How long a complete scan may wait for odometry to reach its stamp (s); after it '
          'the fused method drops the scan, the single-scan methods do without the pose.',
          0.0, 60.0),
    Param('grid_range_step', 0.01, 'Range step of the polar sampling that builds the grid (m).',
          0.001, 0.5),
    Param('grid_bearing_step', math.radians(0.5),
          'Bearing step of the polar sampling that builds the grid (rad).', 1e-4, 0.5),
    Param('liveliness_lease', 0.5,
          'Liveliness lease offered on rfid/estimate (AUTOMATIC, s of wall clock); shorter '
          'than the lease the planner requests. 0: none offered.', 0.0, 3600.0,
          read_only=True),
    Param('markers.outlines', True,
          'Draw the outline of every grid cell on rfid/markers (else only nominal points).'),
    Param(FUSION + 'cell_size', 0.0,
          'fused: cell size of the belief histogram (m); 0 for auto (radius / 90, at least '
          '0.05 m).', 0.0, 10.0),
    Param(FUSION + 'radius', 0.0,
          "fused: radius of the belief histogram (m); 0 for auto (1.1 times the model's "
          'maximum read range).', 0.0, 200.0),
    Param(FUSION + 'drift_per_m', FusionConfig.drift_per_m,
          'fused: odometry position drift stddev per metre driven.', 0.0, 10.0),
    Param(FUSION + 'drift_per_rad', FusionConfig.drift_per_rad,
          'fused: bearing drift stddev (rad) per rad turned, times the range.', 0.0, 10.0),
    Param(FUSION + 'floor', FusionConfig.floor,
          'fused: smallest probability of a belief cell relative to uniform.', 1e-9, 0.49),
    Param(FUSION + 'reset_log_ratio', FusionConfig.reset_log_ratio,
          'fused: a scan this much (nats) better explained by a fresh prior than by the '
          'prediction resets the belief.', 1e-3, 1000.0),
) + SENSOR_PARAMS


def fusion_params(values: Mapping[str, Any]) -> dict[str, Any]:
    """FusionConfig keyword arguments from the node's ``fusion.*`` values (0 size = auto)."""
    out = {k[len(FUSION):]: float(v) for k, v in values.items() if k.startswith(FUSION)}
    for key in ('cell_size', 'radius'):
        if out.get(key) == 0.0:
            out[key] = None
    return out


def check_params(values: Mapping[str, Any]) -> str | None:
    """Cross-field check: the sensor model, and a belief histogram of a workable size."""
    reason = check_sensor(values)
    if reason or values['method'] != 'fused':
        return reason
    try:
        config = FusionConfig(**fusion_params(values))
    except ValueError as err:
        return f'fusion: {err}'
    radius = config.radius or sensor_model_from(values).max_range * 1.1
    cell = config.cell_size or max(0.05, radius / 90.0)
    side = 2 * (math.ceil(radius / cell) + 1) + 1
    if side * side > MAX_BELIEF_CELLS:
        return (f'fusion: {side}^2 belief cells exceed {MAX_BELIEF_CELLS}: fusion.cell_size '
                f'{cell} m is too fine for radius {radius} m')
    return None


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _moved(a: Pose2D, b: Pose2D, tol: float = 1e-3) -> bool:
    return (math.hypot(a.x - b.x, a.y - b.y) > tol
            or abs(math.remainder(a.yaw - b.yaw, math.tau)) > tol)


class LocalizerNode(Node):
    """Reads in, one estimate per complete scan out."""

    def __init__(self, **kwargs) -> None:
        super().__init__('rfid_localizer', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=check_params,
                                 on_change=lambda _: self._configure())
        self.health = Health(self, 'localizer', 'rfid_localizer', status=self._status)
        self._odom = OdomHistory()
        self._waiting: list = []
        self._last_fused: tuple | None = None
        # AUTOMATIC liveliness: the planner learns within its lease that this node is gone.
        self._pub = self.create_publisher(TargetEstimate, 'rfid/estimate',
                                          liveliness_qos(self.params['liveliness_lease']))
        # Both latched, each keeping its own last message: a viewer that joins late gets the
        # grid and the latest estimate.
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._cells_pub = self.create_publisher(MarkerArray, 'rfid/markers', latched)
        self._estimate_markers_pub = self.create_publisher(MarkerArray, 'rfid/markers', latched)
        self.create_subscription(RfidRead, 'rfid/reads', self._on_read, 100)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        self._configure()
        self._expiry = self.create_timer(0.5, self._expire)

    def _configure(self) -> None:
        p = self.params
        self.model = sensor_model_from(p.values)
        self.codebook = Codebook.generate(self.model, dr=p['grid_range_step'],
                                          dbearing=p['grid_bearing_step'])
        tuning = fusion_params(p.values) if p['method'] == 'fused' else {}
        self.estimator = make_estimator(p['method'], self.model, self.codebook,
                                        p['lower_quantile'], **tuning)
        self._last_fused = None
        self.assembler = ScanAssembler(self.model.plan, p['scan_timeout'])
        self._cells_pub.publish(cell_markers(self.codebook.cells, p['frame_id'],
                                             p['markers.outlines']))
        self.get_logger().info(f'{p["method"]} estimator on a grid of '
                               f'{len(self.codebook.cells)} cells')

    def _status(self) -> tuple[bytes, str]:
        a = self.assembler
        if sum(a.dropped.values()) or sum(a.incomplete.values()):
            return WARN, 'dropped reads or incomplete scans (see counters)'
        return OK, f'{a.completed} scans localized'

    def _on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        if not all(math.isfinite(v) for v in (p.x, p.y, q.x, q.y, q.z, q.w)):
            self.health.problem('bad_odom', 'non-finite odometry ignored')
            return
        yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
        self._odom.add(_seconds(msg.header.stamp), Pose2D(p.x, p.y, yaw))
        self._drain()

    def _drain(self) -> None:
        # Reads and odometry arrive on separate topics; a scan is localized with the pose the
        # robot had when it ended, so it waits (boundedly) for odometry to reach that stamp.
        while self._waiting:
            scan = self._waiting[0]
            pose = self._odom.pose_at(scan.end)
            now = self.get_clock().now().nanoseconds * 1e-9
            late = now - scan.end > self.params['odom_wait']
            if pose is None and not late:
                return
            self._waiting.pop(0)
            start = self._odom.pose_at(scan.start)
            if pose is not None and start is not None and _moved(start, pose):
                # Reads from two poses describe no single place: never fuse such a scan.
                self.health.problem('moving_scans', f'scan {scan.scan_id} dropped: the robot '
                                    'moved during it')
                continue
            if pose is None and self.params['method'] == 'fused':
                # Fusing with a pose from before the scan would put it in the wrong place.
                latest = self._odom.latest_stamp
                self.health.problem('odom_lag', f'scan {scan.scan_id} dropped: no odometry up '
                                    f'to its end (newest {"none" if latest is None else latest})')
                continue
            last = self._last_fused
            if (last is not None and pose is not None and not _moved(last[0], pose)
                    and np.array_equal(last[1], scan.code)):
                # The same code from the same pose says nothing new; fusing it again would
                # only make the belief overconfident (and depend on how long the robot waits).
                self.health.count('repeated_scans')
                self._publish(scan, last[2])
                continue
            estimate = self.estimator.update(scan.code, pose)
            if pose is not None:
                self._last_fused = (pose, scan.code.copy(), estimate)
            self._publish(scan, estimate)

    def _on_read(self, msg: RfidRead) -> None:
        read = Read(msg.scan_id, msg.index, msg.count, msg.intensity_db, msg.angle,
                    msg.status == RfidRead.STATUS_OK, bool(msg.found), _seconds(msg.header.stamp))
        if msg.status not in (RfidRead.STATUS_OK, RfidRead.STATUS_FAILED):
            self.health.problem('dropped.bad_status', f'read with unknown status {msg.status}')
            return
        now = self.get_clock().now().nanoseconds * 1e-9
        if now > 0.0 and read.stamp - now > self.params['scan_timeout']:
            # A scan ending in the future would wait for odometry that never comes.
            self.health.problem('dropped.future_stamp',
                                f'read stamped {read.stamp - now:.3g} s in the future')
            return
        before = (sum(self.assembler.dropped.values()), sum(self.assembler.incomplete.values()))
        scan = self.assembler.add(read)
        self._report(before)
        if scan is None:
            return
        self._waiting.append(scan)
        self._drain()

    def _report(self, before: tuple[int, int]) -> None:
        a = self.assembler
        if sum(a.dropped.values()) > before[0]:
            reason = max(a.dropped, key=lambda k: a.dropped[k])
            self.health.problem('dropped_reads', f'dropped a read ({reason})')
        if sum(a.incomplete.values()) > before[1]:
            self.health.problem('incomplete_scans', 'a scan did not complete')

    def _expire(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        if self.assembler.expire(now):
            self.health.problem('incomplete_scans', 'a scan timed out')
        self._drain()

    def _publish(self, scan, e: Estimate) -> None:
        numbers = (e.range, e.bearing, e.range_stddev, e.bearing_stddev, e.x, e.y)
        if e.found and not all(math.isfinite(v) for v in numbers):
            # Never hand the planner a number it cannot trust.
            self.health.problem('bad_estimates', f'non-finite estimate for scan {scan.scan_id}')
            return
        msg = TargetEstimate()
        msg.header.stamp = Time(nanoseconds=int(round(scan.end * 1e9))).to_msg()
        msg.header.frame_id = self.params['frame_id']
        msg.scan_start = Time(nanoseconds=int(round(scan.start * 1e9))).to_msg()
        msg.scan_id = scan.scan_id
        msg.found = bool(e.found)
        msg.range = float(e.range) if e.found else 0.0
        msg.bearing = float(e.bearing) if e.found else 0.0
        msg.range_stddev = float(e.range_stddev) if e.found else 0.0
        msg.bearing_stddev = float(e.bearing_stddev) if e.found else 0.0
        msg.range_lower = float(e.range_lower) if e.found else math.nan
        msg.position.x = float(e.x) if e.found else 0.0
        msg.position.y = float(e.y) if e.found else 0.0
        msg.code = [bool(b) for b in e.code]
        msg.cell = int(e.cell)
        msg.exact = bool(e.exact)
        msg.method = self.params['method']
        self.health.count('estimates')
        self._pub.publish(msg)
        self._estimate_markers_pub.publish(
            estimate_markers(e, msg.header.frame_id, msg.header.stamp))


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_localizer localizer_node`."""
    return run_node(LocalizerNode, 'localizer_node', args)


if __name__ == '__main__':
    sys.exit(main())
