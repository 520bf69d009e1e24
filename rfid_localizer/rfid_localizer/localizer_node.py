"""localizer_node: assembles scans from ``rfid/reads`` and publishes ``rfid/estimate``."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
import sys
from typing import Any

from geometry_msgs.msg import PointStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from rfid_core.geometry import (
    ANTENNA_FRAME,
    AntennaMount,
    in_frame,
    rotate_covariance,
)
from rfid_core.kinematics import Pose2D
from rfid_core.names import OdomFrame, resolve_frame
from rfid_core.sensor_model import SensorModel
from rfid_core.settings import specs
from rfid_interfaces.msg import RfidRead, TargetEstimate
from rfid_localizer.assembler import Read, Scan
from rfid_localizer.calibration import Calibration, load_calibration
from rfid_localizer.codebook import Codebook
from rfid_localizer.estimators import (
    DEFAULT_METHOD,
    Estimate,
    Estimator,
    FUSED_METHODS,
    make_estimator,
    METHODS,
    polar,
)
from rfid_localizer.fusion import FusionConfig, JOINT_CELLS_PER_RADIUS, MAX_JOINT_VALUES
from rfid_localizer.localizer_core import LocalizerCore, LocalizerOutput
from rfid_localizer.markers import cell_markers, estimate_markers
from rfid_localizer.scan_sync import SyncConfig
from rfid_ros import convert
from rfid_ros.health import Health, OK
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters
from rfid_ros.qos import liveliness_qos, odom_qos
from rfid_ros.sensor_params import BELIEF_SENSOR_PARAMS, check_sensor, sensor_model_from
from rfid_ros.settings_params import build, params_of

FUSION = 'fusion.'
# FusionConfig's fields the node does not declare: the method says whether the range scale
# is learnt (adaptive) or not (fused).
NODE_FUSION_EXCLUDED = ('learn_scale',)
ANTENNA = 'antenna.'
MAX_BELIEF_CELLS = 1_000_000  # the most TagBelief accepts

PARAMS = (
    Param('method', DEFAULT_METHOD,
          'Estimator: grid (the paper: cell nominal point), ml (single-scan maximum '
          'likelihood), fused (recursive Bayes across scans) or adaptive (fused with the '
          "reader's range scale learnt jointly).",
          choices=METHODS),
    Param('lower_quantile', 0.02,
          "Share of the belief allowed nearer than an estimate's range_lower.", 0.0, 0.49),
    Param('frame_id', 'base_link', 'Frame of the estimates (the robot base); relative to '
          "the node's namespace unless it starts with /."),
    Param('scan_timeout', 5.0, 'A scan with no new read for this long is dropped (s).',
          0.01, 600.0),
    Param('odom_wait', 5.0,
          'How long a complete scan may wait for odometry to reach its stamp (s); after it '
          'the fused method drops the scan, the single-scan methods do without the pose.',
          0.0, 60.0),
    Param('base_pointing', False,
          "The reader turns the robot in place during its scans (the reader's pointing "
          'base): a scan is dropped only when the position moved during it or it ended off '
          "its frame's heading (see base_pointing_tolerance), not for the turns."),
    Param('base_pointing_tolerance', 0.02,
          "base_pointing: the reader's pan_tolerance (rad): how far off each scan angle, and "
          'off its heading at the end, the reader leaves the robot.', 1e-4, math.pi),
    Param('grid_range_step', 0.01, 'Range step of the polar sampling that builds the grid (m).',
          0.001, 0.5),
    Param('grid_bearing_step', math.radians(0.5),
          'Bearing step of the polar sampling that builds the grid (rad).', 1e-4, 0.5),
    Param('liveliness_lease', 0.5,
          'Liveliness lease offered on rfid/estimate (AUTOMATIC, s of wall clock); shorter '
          'than the lease the planner requests. 0: none offered.', 0.0, 3600.0,
          read_only=True),
    Param('calibration_file', '',
          'A calibration written by calibrate (YAML): its fitted model replaces the sensor.* '
          "model and its range scale's stddev sets the scale prior; refused if malformed "
          'or for another scan plan (sensor.intensities_db / sensor.angles). Empty: none.'),
    Param('calibration_scale_prior', True,
          "adaptive: the calibration's range scale stddev is the scale prior's (else "
          'fusion.scale_sigma, e.g. when tags vary more than the calibrated one).'),
    Param('markers.outlines', True,
          'Draw the outline of every grid cell on rfid/markers (else only nominal points).'),
    Param(FUSION + 'cell_size', 0.0,
          'fused: cell size of the belief histogram (m); 0 for auto (radius / 90, at least '
          '0.05 m).', 0.0, 10.0),
    Param(FUSION + 'radius', 0.0,
          "fused: radius of the belief histogram (m); 0 for auto (1.1 times the model's "
          'maximum read range).', 0.0, 200.0),
) + tuple(params_of(FusionConfig, FUSION, exclude=NODE_FUSION_EXCLUDED)) + BELIEF_SENSOR_PARAMS + (
    tuple(params_of(AntennaMount, ANTENNA))) + (
    Param('antenna_frame', ANTENNA_FRAME,
          "The antenna's frame, a static transform from frame_id at the mount (antenna.*) on "
          "/tf_static; relative to the node's namespace unless it starts with /."),
    Param('world_frame', '',
          'A world-fixed frame to publish the tag pose in too (rfid/tag_pose/world) once TF '
          '(/tf, /tf_static) gives its transform to the odometry frame directly; empty: the '
          'odometry frame only.'),
    Param('odom_frame', '',
          'The odometry frame (header.frame_id) followed; odometry in any other frame is '
          'refused and counted (wrong_odom_frame). Empty: the first frame seen.',
          read_only=True),
)


def fusion_params(values: Mapping[str, Any]) -> dict[str, Any]:
    """FusionConfig keyword arguments from the node's ``fusion.*`` values (0 size = auto).
    The node has no ``fusion.learn_scale``: its method says whether the range scale is learnt
    (adaptive) or not (fused)."""
    out: dict[str, Any] = {f.name: values[FUSION + f.name] for f, _ in specs(FusionConfig)
                           if f.name not in NODE_FUSION_EXCLUDED}
    for key in ('cell_size', 'radius'):
        size = values[FUSION + key]
        out[key] = None if size == 0.0 else size
    return out


@dataclass(frozen=True)
class Pipeline:
    """What the node builds from its parameters: the model, the grid, the estimator and the
    rules of its scan synchroniser."""

    model: SensorModel
    codebook: Codebook
    estimator: Estimator
    sync: SyncConfig
    calibration: Calibration | None = None
    mount: AntennaMount = AntennaMount()


def calibration_of(values: Mapping[str, Any]) -> Calibration | None:
    """The calibration the parameters name (None: none); ValueError with the reason."""
    path = str(values.get('calibration_file', '') or '')
    if not path:
        return None
    plan = sensor_model_from(values).plan
    try:
        return load_calibration(path, plan)
    except ValueError as err:
        raise ValueError(f'calibration_file: {err}') from None


def build_pipeline(values: Mapping[str, Any]) -> Pipeline:
    """Everything the parameters configure; ValueError with the reason if they cannot.

    The cross check of the parameters is this very construction, so a value accepted at
    runtime can never fail where the same value at start is refused.
    """
    reason = check_sensor(values)
    if reason:
        raise ValueError(reason)
    try:
        mount = build(AntennaMount, values, ANTENNA)
    except ValueError as err:
        raise ValueError(f'antenna: {err}') from None
    model = sensor_model_from(values)
    calibration = calibration_of(values)
    if calibration is not None:
        model = calibration.model
    tuning: dict[str, Any] = {}
    if values['method'] in FUSED_METHODS:
        tuning = fusion_params(values)
        if (calibration is not None and values.get('calibration_scale_prior', True)
                and math.isfinite(calibration.range_scale_stddev)):
            tuning['scale_sigma'] = min(max(calibration.range_scale_stddev, 0.01), 5.0)
        if calibration is not None and math.isfinite(calibration.rssi_offset_db):
            tuning['rssi_offset_db'] = calibration.rssi_offset_db
        try:
            config = FusionConfig(**{'learn_scale': values['method'] == 'adaptive', **tuning})
        except ValueError as err:
            raise ValueError(f'fusion: {err}') from None
        # The belief's size first: it is cheap to compute and the grid is not.
        radius = config.radius or model.max_range * 1.1
        per_radius = JOINT_CELLS_PER_RADIUS if config.learn_scale else 90.0
        cell = config.cell_size or max(0.05, radius / per_radius)
        # A cell far finer than the radius overflows the count: as many cells as it is.
        ratio = radius / cell
        side = 2 * (math.ceil(ratio) + 1) + 1 if math.isfinite(ratio) else math.inf
        if side * side > MAX_BELIEF_CELLS:
            raise ValueError(f'fusion: {side}^2 belief cells exceed {MAX_BELIEF_CELLS}: '
                             f'fusion.cell_size {cell} m is too fine for radius {radius} m')
        if config.learn_scale and side * side * config.n_scales > MAX_JOINT_VALUES:
            raise ValueError(f'fusion: {side}^2 cells x {config.n_scales} scales exceed '
                             f'{MAX_JOINT_VALUES}: coarser cells or fewer scales')
    try:
        codebook = Codebook.generate(model, dr=values['grid_range_step'],
                                     dbearing=values['grid_bearing_step'])
    except ValueError as err:
        raise ValueError(f'grid (grid_range_step, grid_bearing_step): {err}') from None
    try:
        estimator = make_estimator(values['method'], model, codebook,
                                   values['lower_quantile'], **tuning)
    except ValueError as err:
        raise ValueError(f'{values["method"]} estimator: {err}') from None
    sync = SyncConfig(scan_timeout=values['scan_timeout'], odom_wait=values['odom_wait'],
                      require_pose=values['method'] in FUSED_METHODS,
                      turning_scans=bool(values['base_pointing']),
                      turn_tolerance=values['base_pointing_tolerance'])
    return Pipeline(model, codebook, estimator, sync, calibration, mount)


def check_params(values: Mapping[str, Any]) -> str | None:
    """Why the parameter values are refused (the reason :func:`build_pipeline` gives), or
    None."""
    try:
        build_pipeline(values)
    except ValueError as err:
        return str(err)
    return None


def _key(values: Mapping[str, Any]) -> tuple:
    return tuple(sorted((k, tuple(v) if isinstance(v, (list, tuple)) or hasattr(v, 'tolist')
                         else v) for k, v in values.items()))


class LocalizerNode(Node):
    """Reads in, one estimate per complete scan out: parameters, topics and conversions
    around a :class:`~rfid_localizer.localizer_core.LocalizerCore`."""

    def __init__(self, **kwargs) -> None:
        super().__init__('rfid_localizer', **kwargs)
        self._built: tuple[tuple, Pipeline] | None = None
        self.params = Parameters(self, PARAMS, cross_check=self._check,
                                 on_change=lambda _: self._configure())
        self.health = Health(self, 'localizer', '', status=self._status)
        self.core: LocalizerCore | None = None
        # AUTOMATIC liveliness: the planner learns within its lease that this node is gone.
        self.estimate_pub = self.create_publisher(TargetEstimate, 'rfid/estimate',
                                          liveliness_qos(self.params['liveliness_lease']))
        # Both latched, each keeping its own last message: a viewer that joins late gets the
        # grid and the latest estimate.
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._cells_pub = self.create_publisher(MarkerArray, 'rfid/markers', latched)
        self._estimate_markers_pub = self.create_publisher(MarkerArray, 'rfid/markers', latched)
        self.create_subscription(RfidRead, 'rfid/reads', self.on_read, 100)
        # The estimate as a standard message too, in the odometry frame, for RViz/Foxglove.
        self._odom = OdomFrame(self.params['odom_frame'])
        self._point_pub = self.create_publisher(PointStamped, 'rfid/estimate/point', 10)
        self._tag_pose_pub = self.create_publisher(PoseWithCovarianceStamped, 'rfid/tag_pose',
                                                   10)
        self._world_pose_pub = self.create_publisher(PoseWithCovarianceStamped,
                                                     'rfid/tag_pose/world', 10)
        # The odometry frame's pose in a world frame, from TF: {(world, odom): pose}.
        self._world: dict[tuple[str, str], Pose2D] = {}
        self._tf_subscribed = False
        # As tf2_ros's static broadcaster: latched, reliable; every publisher keeps its own.
        self._tf_static_pub = self.create_publisher(TFMessage, '/tf_static', latched)
        self.create_subscription(Odometry, 'odom', self.on_odom, odom_qos())
        self._configure()
        self._expiry = self.create_timer(0.5, self.on_timer)

    def _check(self, values: Mapping[str, Any]) -> str | None:
        # Build what the values configure (kept for _configure, which follows an accepted
        # change): any reason it cannot be built refuses the change.
        key = _key(values)
        if self._built is not None and self._built[0] == key:
            return None
        try:
            self._built = (key, build_pipeline(values))
        except ValueError as err:
            return str(err)
        return None

    def _configure(self) -> None:
        p = self.params
        if self._check(p.values) is not None or self._built is None:
            raise ValueError('parameters that cannot be built were accepted')
        pipeline = self._built[1]
        self.model, self.codebook, self.estimator = (pipeline.model, pipeline.codebook,
                                                     pipeline.estimator)
        self.mount = pipeline.mount
        self._publish_antenna_frame()
        if p['world_frame'] and not self._tf_subscribed:
            # Only a node asked for a world frame listens to TF (it is busy).
            self.create_subscription(TFMessage, '/tf', self.on_tf, 100)
            self.create_subscription(TFMessage, '/tf_static', self.on_tf, QoSProfile(
                depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
            self._tf_subscribed = True
        if self.core is None:
            self.core = LocalizerCore(self.estimator, self.model.plan, pipeline.sync,
                                      self.mount)
        else:
            self.core.configure(self.estimator, self.model.plan, pipeline.sync, self.mount)
        self.health.set_hardware_id(f'{p["method"]} localizer on a grid of '
                                    f'{len(self.codebook.cells)} cells')
        # The grid is the antenna's (the scans' frame).
        self._cells_pub.publish(cell_markers(self.codebook.cells, self._antenna_frame(),
                                             p['markers.outlines']))
        self.get_logger().info(f'{p["method"]} estimator on a grid of '
                               f'{len(self.codebook.cells)} cells')
        if pipeline.calibration is not None:
            c = pipeline.calibration
            self.get_logger().info(f'calibrated sensor model from {p["calibration_file"]}: '
                                   f'{self.model.to_params()}; range scale prior '
                                   f'{c.range_scale:.3f} +- {c.range_scale_stddev:.3f}')

    def _status(self) -> tuple[bytes, str]:
        # Dropped reads and incomplete scans are Health problems: WARN while recent only.
        text = f'{self.core.completed} scans localized'
        offset = self.core.rssi_offset() if self.params['fusion.learn_rssi_offset'] else None
        if offset is not None:
            text += f'; RSSI offset {offset[0]:+.1f} +- {offset[1]:.1f} dB'
        return OK, text

    def _frame(self) -> str:
        return resolve_frame(self.params['frame_id'], self.get_namespace())

    def _antenna_frame(self) -> str:
        # At the base's origin the antenna's frame is the base's: the figures of a point
        # robot need no TF.
        if self.mount.at_origin:
            return self._frame()
        return resolve_frame(self.params['antenna_frame'], self.get_namespace())

    def _publish_antenna_frame(self) -> None:
        child = resolve_frame(self.params['antenna_frame'], self.get_namespace())
        self._tf_static_pub.publish(TFMessage(transforms=[convert.transform(
            self._frame(), child, self.mount.antenna_pose(Pose2D()),
            self.get_clock().now().to_msg())]))

    def on_tf(self, msg: TFMessage) -> None:
        """TF (``/tf``, ``/tf_static``): keep the odometry frame's pose in ``world_frame``."""
        world = self._world_frame()
        for t in msg.transforms:
            if t.header.frame_id != world or t.child_frame_id != self._odom_frame_id:
                continue
            pose = convert.transform_pose2d(t.transform)
            if pose is None:
                self.health.problem('bad_tf', f'non-finite transform {world} -> '
                                    f'{t.child_frame_id} ignored')
                continue
            self._world[(world, t.child_frame_id)] = pose

    def _world_frame(self) -> str:
        return resolve_frame(self.params['world_frame'], self.get_namespace())

    def _now(self) -> float:
        return convert.clock_seconds(self.get_clock())

    @property
    def _odom_frame_id(self) -> str:
        # Before any odometry: the conventional name (REP 105).
        return self._odom.frame or 'odom'

    def on_odom(self, msg: Odometry) -> None:
        """One odometry message (the ``odom`` subscription)."""
        pose = convert.pose2d(msg.pose.pose)
        if pose is None:
            self.health.problem('bad_odom', 'non-finite odometry ignored')
            return
        refused = self._odom.refuse(msg.header.frame_id)
        if refused:
            self.health.problem('wrong_odom_frame', refused)
            return
        self._act(self.core.add_odom(convert.seconds(msg.header.stamp), pose, self._now()))

    def on_read(self, msg: RfidRead) -> None:
        """One read (the ``rfid/reads`` subscription)."""
        if msg.status not in (RfidRead.STATUS_OK, RfidRead.STATUS_FAILED):
            self.health.problem('dropped.bad_status', f'read with unknown status {msg.status}')
            return
        read = Read(msg.scan_id, msg.index, msg.count, msg.intensity_db, msg.angle,
                    msg.status == RfidRead.STATUS_OK, bool(msg.found),
                    convert.seconds(msg.header.stamp), float(msg.rssi), msg.epc)
        self._act(self.core.add_read(read, self._now()))

    def on_timer(self) -> None:
        """The clock tick: silent scans time out, waits for odometry end."""
        self._act(self.core.tick(self._now()))

    def _act(self, out: LocalizerOutput) -> None:
        for problem in out.problems:
            self.health.problem(problem.counter, problem.message)
        for name in out.counts:
            self.health.count(name)
        for line in out.logs:
            self.get_logger().info(line)
        for p in out.published:
            self._publish(p.scan, p.estimate, p.pose)

    def _publish(self, scan: Scan, e: Estimate, pose: Pose2D | None = None) -> None:
        msg = TargetEstimate()
        msg.header.stamp = convert.stamp(scan.end)
        msg.header.frame_id = self._frame()
        msg.scan_start = convert.stamp(scan.start)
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
        msg.range_scale = float(e.range_scale) if e.found else math.nan
        msg.range_scale_stddev = float(e.range_scale_stddev) if e.found else math.nan
        self.estimate_pub.publish(msg)
        if e.found and pose is not None:
            x, y, cov = in_frame(pose, polar(e))
            point = PointStamped()
            point.header.stamp = msg.header.stamp
            point.header.frame_id = self._odom_frame_id
            point.point.x, point.point.y = float(x), float(y)
            self._point_pub.publish(point)
            self._tag_pose_pub.publish(convert.pose_with_covariance(
                x, y, cov, self._odom_frame_id, msg.header.stamp))
            world = self._world.get((self._world_frame(), self._odom_frame_id))
            if self.params['world_frame'] and world is not None:
                wx, wy = world.to_world(x, y)
                self._world_pose_pub.publish(convert.pose_with_covariance(
                    wx, wy, rotate_covariance(cov, world.yaw), self._world_frame(),
                    msg.header.stamp))
        self._estimate_markers_pub.publish(
            estimate_markers(e, msg.header.frame_id, msg.header.stamp))


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_localizer localizer_node`."""
    return run_node(LocalizerNode, 'localizer_node', args)


if __name__ == '__main__':
    sys.exit(main())
