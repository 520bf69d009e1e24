"""LocalizerNode in process: reads in, estimates, markers, the antenna frame and the tag pose
out, bad input refused.

Nodes run on a SingleThreadedExecutor with a private Context (the ``context`` fixture of
conftest.py), each test in a namespace of its own; every wait is a bounded spin until a
condition holds.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import math
import os

from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.time import Time
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from rfid_core.geometry import polar_covariance
from rfid_core.kinematics import Pose2D
from rfid_interfaces.msg import RfidRead, TargetEstimate
from rfid_localizer.codebook import Codebook
from rfid_localizer.localizer_node import LocalizerNode
from rfid_localizer.markers import CELLS_NS, ESTIMATE_NS
from rfid_ros import convert
from rfid_ros.testing import spin_until

TAG = (1.5, 0.3)  # the tag in the base frame (m): in the second ring, ahead


class Rig:
    """A localizer, a test node that feeds it and listens to it, and their executor."""

    _count = 0

    def __init__(self, ctx, **overrides) -> None:
        Rig._count += 1
        ns = f'/t_localizer_{os.getpid()}_{Rig._count}'
        # The paper's plan (sensor.levels 0: the lists as given): 12 reads a scan.
        values = {'sensor.levels': 0, **overrides}
        self.node = LocalizerNode(namespace=ns, context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()])
        self.peer = Node('localizer_peer', namespace=ns, context=ctx)
        self.reads = self.peer.create_publisher(RfidRead, 'rfid/reads', 100)
        self.odom = self.peer.create_publisher(Odometry, 'odom', 10)
        self.estimates: list[TargetEstimate] = []
        self.markers: list[MarkerArray] = []
        self.peer.create_subscription(TargetEstimate, 'rfid/estimate',
                                      self.estimates.append, 10)
        latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.peer.create_subscription(MarkerArray, 'rfid/markers', self.markers.append,
                                      latched)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        self.t0 = self.node.get_clock().now().nanoseconds * 1e-9
        self.next_scan = 1

    def spin_until(self, condition: Callable[[], bool], timeout: float = 10.0) -> bool:
        return spin_until(self.executor, condition, timeout)

    def code(self) -> np.ndarray:
        return self.node.model.p_found(np.array([TAG[0]]), np.array([TAG[1]]))[0] > 0.5

    def read(self, scan_id: int, index: int, t: float, found: bool | None = None,
             **fields) -> RfidRead:
        """The read ``index`` of a scan of the tag at TAG, stamped t s after the start."""
        plan = self.node.model.plan
        i, j = plan.read_order()[index % plan.n_reads]
        msg = RfidRead(scan_id=scan_id, index=index, count=plan.n_reads,
                       intensity_db=plan.intensities_db[i], angle=plan.angles[j],
                       status=RfidRead.STATUS_OK, rssi=math.nan)
        msg.found = bool(self.code()[i, j]) if found is None else found
        msg.header.stamp = Time(nanoseconds=int((self.t0 + t) * 1e9)).to_msg()
        msg.header.frame_id = 'base_link'
        for k, v in fields.items():
            setattr(msg, k, v)
        return msg

    def scan(self, t: float) -> list[RfidRead]:
        scan_id, self.next_scan = self.next_scan, self.next_scan + 1
        return [self.read(scan_id, k, t + 0.01 * k) for k in range(self.node.model.plan.n_reads)]

    def publish_odom(self, t: float, x: float = 0.0, frame: str = '') -> None:
        msg = Odometry()
        msg.header.stamp = Time(nanoseconds=int((self.t0 + t) * 1e9)).to_msg()
        msg.header.frame_id = frame
        msg.pose.pose.position.x = x
        msg.pose.pose.orientation.w = 1.0
        self.odom.publish(msg)

    def feed(self, reads: list[RfidRead], odom_after: float | None = None) -> None:
        for msg in reads:
            self.reads.publish(msg)
        if odom_after is not None:
            self.publish_odom(odom_after)

    def dropped(self) -> int:
        return sum(self.node.core.sync.assembler.dropped.values())

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()


@pytest.fixture
def make_rig(context) -> Iterator[Callable[..., Rig]]:
    rigs: list[Rig] = []

    def make(**overrides) -> Rig:
        rig = Rig(context, **overrides)
        rigs.append(rig)
        return rig
    yield make
    for rig in rigs:
        rig.close()


def _markers(arrays: list[MarkerArray], ns: str) -> list[Marker]:
    return [m for a in arrays for m in a.markers if m.ns == ns]


@pytest.mark.parametrize('method', ['grid', 'fused'])
def test_a_complete_scan_gives_one_estimate_of_its_cell(make_rig, method):
    rig = make_rig(method=method)
    rig.publish_odom(-1.0)
    rig.feed(rig.scan(0.0), odom_after=1.0)
    assert rig.spin_until(lambda: rig.estimates)
    e, = rig.estimates
    expected = rig.node.codebook.cell_for_code(rig.code())
    assert e.found and e.scan_id == 1 and e.method == method
    assert e.cell == expected.index and e.exact
    assert list(e.code) == list(rig.node.model.plan.flatten(rig.code()))
    if method == 'grid':
        assert e.range == pytest.approx(expected.range, abs=1e-6)
        assert e.position.x == pytest.approx(expected.x, abs=1e-6)
    assert math.hypot(e.position.x - TAG[0], e.position.y - TAG[1]) < 1.0


def test_malformed_reads_are_dropped_and_counted(make_rig):
    rig = make_rig(method='grid')
    rig.publish_odom(-1.0)
    good = rig.scan(0.0)
    first = good[0]
    bad = [
        rig.read(1, 1, 0.2, angle=math.nan),
        rig.read(1, 2, 0.2, intensity_db=4.5),
        rig.read(1, 0, 0.2, found=not first.found),  # duplicate of read 0, flipped
        rig.read(1, 12, 0.2),
        rig.read(99, 3, -0.5),  # another scan, older than this one
    ]
    rig.feed(good[:-1] + bad)
    assert rig.spin_until(lambda: rig.dropped() == len(bad))
    a = rig.node.core.sync.assembler
    assert {k: v for k, v in a.dropped.items() if v} == {
        'non_finite': 1, 'unknown_intensity': 1, 'duplicate': 1, 'index_out_of_range': 1,
        'late_or_mixed_scan': 1}
    assert rig.node.health.counters['dropped_reads'] == len(bad)
    assert rig.estimates == []
    # the scan survives them: its last read completes it with the code it had
    rig.feed(good[-1:], odom_after=1.0)
    assert rig.spin_until(lambda: rig.estimates)
    e, = rig.estimates
    assert e.scan_id == 1
    assert list(e.code) == list(rig.node.model.plan.flatten(rig.code()))


def test_unknown_status_is_dropped(make_rig):
    rig = make_rig(method='grid')
    rig.feed([rig.read(1, 0, 0.0, status=7)])
    assert rig.spin_until(lambda: rig.node.health.counters['dropped.bad_status'] == 1)
    assert rig.node.core.sync.assembler.open_scan is None


def test_a_failed_read_gives_no_estimate(make_rig):
    rig = make_rig(method='grid')
    rig.publish_odom(-1.0)
    reads = rig.scan(0.0)
    reads[5].status = RfidRead.STATUS_FAILED
    reads[5].found = False
    reads[5].error = 'timeout'
    rig.feed(reads, odom_after=1.0)
    assert rig.spin_until(lambda: rig.node.core.sync.assembler.incomplete['failed_reads'] == 1)
    assert rig.estimates == []
    rig.feed(rig.scan(2.0), odom_after=3.0)
    assert rig.spin_until(lambda: rig.estimates)
    assert [e.scan_id for e in rig.estimates] == [2]


def test_markers_show_the_cells_latched_and_each_estimate(make_rig):
    rig = make_rig(method='grid')
    n_cells = len(rig.node.codebook.cells)
    assert rig.spin_until(lambda: _markers(rig.markers, CELLS_NS))
    points = [m for m in _markers(rig.markers, CELLS_NS) if m.type == Marker.SPHERE_LIST]
    assert len(points) == 1 and len(points[0].points) == n_cells
    # Relative frame ids follow the node's namespace.
    assert points[0].header.frame_id == rig.node.get_namespace().lstrip('/') + '/base_link'
    lines = [m for m in _markers(rig.markers, CELLS_NS) if m.type == Marker.LINE_LIST]
    assert len(lines) == 1 and len(lines[0].points) % 2 == 0 and lines[0].points

    rig.publish_odom(-1.0)
    rig.feed(rig.scan(0.0), odom_after=1.0)
    assert rig.spin_until(lambda: rig.estimates and _markers(rig.markers, ESTIMATE_NS))
    e = rig.estimates[0]
    ellipse, = [m for m in _markers(rig.markers, ESTIMATE_NS) if m.type == Marker.CYLINDER]
    assert ellipse.action == Marker.ADD
    assert ellipse.pose.position.x == pytest.approx(e.position.x)
    assert ellipse.pose.position.y == pytest.approx(e.position.y)
    assert ellipse.scale.x == pytest.approx(max(2.0 * e.range_stddev, 0.02), rel=1e-6)
    assert ellipse.header.stamp == e.header.stamp

    # a late viewer still gets the grid and the last estimate
    late: list[MarkerArray] = []
    latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    rig.peer.create_subscription(MarkerArray, 'rfid/markers', late.append, latched)
    assert rig.spin_until(lambda: _markers(late, CELLS_NS) and _markers(late, ESTIMATE_NS))

    # a reconfiguration publishes the grid again; without outlines, they are deleted
    before = len(rig.markers)
    assert rig.node.set_parameters([Parameter('markers.outlines', value=False)])[0].successful
    assert rig.spin_until(lambda: len(rig.markers) > before)
    again = _markers(rig.markers[before:], CELLS_NS)
    assert [(m.id, m.action) for m in again] == [(0, Marker.ADD), (1, Marker.DELETE)]


def test_not_found_deletes_the_estimate_marker(make_rig):
    rig = make_rig(method='grid')
    rig.publish_odom(-1.0)
    reads = rig.scan(0.0)
    for r in reads:
        r.found = False
    rig.feed(reads, odom_after=1.0)
    assert rig.spin_until(lambda: rig.estimates and _markers(rig.markers, ESTIMATE_NS))
    assert not rig.estimates[0].found
    assert {m.action for m in _markers(rig.markers, ESTIMATE_NS)} == {Marker.DELETE}


def test_fusion_parameters_reach_the_estimator(make_rig):
    rig = make_rig(**{'fusion.drift_per_m': 0.2, 'fusion.cell_size': 0.1})
    config = rig.node.estimator.belief.config
    assert config.drift_per_m == 0.2 and config.cell_size == 0.1 and config.radius is None
    assert rig.node.set_parameters([Parameter('fusion.reset_log_ratio', value=3.0)])[0] \
        .successful
    assert rig.node.estimator.belief.config.reset_log_ratio == 3.0


@pytest.mark.parametrize('name, value, reason', [
    ('fusion.drift_per_m', -0.1, 'out of range'),
    ('fusion.reset_log_ratio', math.nan, 'out of range'),
    ('fusion.cell_size', 0.001, 'too fine'),
    ('method', 'magic', 'one of'),
    ('sensor.ranges', [4.0, 3.0, 2.0, 1.0], 'sensor'),
    # learning an offset with a prior of 0 dB (the default rssi_offset_sigma_db)
    ('fusion.learn_rssi_offset', True, 'learn_rssi_offset needs rssi_offset_sigma_db > 0'),
])
def test_bad_parameters_are_refused_with_a_reason(make_rig, name, value, reason):
    rig = make_rig()
    estimator = rig.node.estimator
    result, = rig.node.set_parameters([Parameter(name, value=value)])
    assert not result.successful
    assert reason in result.reason
    assert rig.node.estimator is estimator


def test_a_read_stamped_before_1970_is_refused_and_the_node_goes_on(make_rig):
    rig = make_rig(method='grid')
    rig.publish_odom(-1.0)
    reads = rig.scan(0.0)
    early = rig.read(reads[0].scan_id, 0, 0.0)
    early.header.stamp.sec, early.header.stamp.nanosec = -5, 0  # the scan's first read
    rig.feed([early] + reads[1:], odom_after=1.0)
    counters = rig.node.health.counters
    assert rig.spin_until(lambda: counters['dropped.before_epoch'] == 1)
    assert rig.estimates == []  # its scan lacks that read
    rig.feed(reads[:1])
    assert rig.spin_until(lambda: rig.estimates)
    rig.feed(rig.scan(2.0), odom_after=3.0)
    assert rig.spin_until(lambda: len(rig.estimates) == 2)
    assert [e.scan_id for e in rig.estimates] == [1, 2]
    assert all(e.header.stamp.sec >= 0 and e.scan_start.sec >= 0 for e in rig.estimates)


@pytest.mark.parametrize('method', ['grid', 'fused'])
def test_a_grid_too_fine_to_build_is_refused_at_runtime_and_estimates_go_on(make_rig, method):
    rig = make_rig(method=method)
    estimator, codebook = rig.node.estimator, rig.node.codebook
    result = rig.node.set_parameters_atomically([
        Parameter('grid_range_step', value=0.001), Parameter('grid_bearing_step', value=1e-4)])
    assert not result.successful and 'too fine' in result.reason
    assert rig.node.estimator is estimator and rig.node.codebook is codebook
    assert rig.node.get_parameter('grid_range_step').value == 0.01
    rig.publish_odom(-1.0)
    rig.feed(rig.scan(0.0), odom_after=1.0)
    assert rig.spin_until(lambda: rig.estimates)
    assert rig.estimates[0].found and rig.estimates[0].method == method


def test_grid_steps_set_one_at_a_time_the_finer_one_is_refused(make_rig):
    # as `ros2 param set` does it: the first step alone still gives a grid that can be built
    rig = make_rig(method='grid')
    first, second = rig.node.set_parameters([
        Parameter('grid_range_step', value=0.001), Parameter('grid_bearing_step', value=1e-4)])
    assert first.successful
    assert not second.successful and 'too fine' in second.reason
    assert rig.node.get_parameter('grid_bearing_step').value == pytest.approx(math.radians(0.5))
    # the fine grid took a while to build: the scan is stamped from now, not from the start
    rig.t0 = rig.node.get_clock().now().nanoseconds * 1e-9
    rig.publish_odom(-1.0)
    rig.feed(rig.scan(0.0), odom_after=1.0)
    assert rig.spin_until(lambda: rig.estimates)
    e, = rig.estimates
    # the accepted range step is in effect: the nominal point is the finer grid's
    fine, coarse = (Codebook.generate(rig.node.model, dr=dr).cell_for_code(rig.code())
                    for dr in (0.001, 0.01))
    assert fine.range != coarse.range
    assert e.range == pytest.approx(fine.range, abs=1e-9)


def _rssi_scan(rig: Rig, t: float, value: Callable[[int, int], float]) -> list[RfidRead]:
    """A scan of the tag at TAG whose read (i, j), if found, reports ``value(i, j)``."""
    plan = rig.node.model.plan
    reads = rig.scan(t)
    for msg in reads:
        i, j = plan.read_order()[msg.index]
        msg.rssi = float(value(i, j)) if msg.found else math.nan
    return reads


def test_rssi_of_the_reads_reaches_the_estimator(make_rig):
    from rfid_core.equivalent_models import rssi_model_for
    params = {'method': 'fused', 'fusion.use_rssi': True, 'fusion.rssi_fading_db': 0.0}
    with_rssi, without, garbage = make_rig(**params), make_rig(**params), make_rig(**params)
    predicted = rssi_model_for(with_rssi.node.model).predicted_dbm(
        np.array([TAG[0]]), np.array([TAG[1]]))[0]
    feeds = ((with_rssi, lambda i, j: round(predicted[i, j])),
             (without, lambda i, j: math.nan),
             (garbage, lambda i, j: math.inf if (i + j) % 2 else 500.0))
    for rig, value in feeds:
        rig.publish_odom(-1.0)
        rig.feed(_rssi_scan(rig, 0.0, value), odom_after=1.0)
        assert rig.spin_until(lambda r=rig: r.estimates)
    a, b, c = (rig.estimates[0] for rig in (with_rssi, without, garbage))
    # The RSSI of the true position narrows the range; NaN or garbage leaves the code's.
    assert a.range_stddev < 0.8 * b.range_stddev
    assert abs(a.range - math.hypot(*TAG)) < abs(b.range - math.hypot(*TAG)) + 0.02
    assert c.range == pytest.approx(b.range) and c.range_stddev == pytest.approx(b.range_stddev)
    counters = garbage.node.health.counters
    found = int(garbage.code().sum())
    assert counters['rssi_ignored.non_finite'] + counters['rssi_ignored.out_of_range'] == found
    assert counters['rssi_ignored.non_finite'] > 0 and counters['rssi_ignored.out_of_range'] > 0
    assert garbage.dropped() == 0


def _scans_of(rig: Rig, scans: list[tuple[str, float]]) -> list[TargetEstimate]:
    """Feed one scan per (epc, x): its found reads name ``epc``, the robot stands at x (m)
    for it and moves between scans; the estimates."""
    for k, (epc, x) in enumerate(scans):
        rig.publish_odom(0.4 * k - 0.1, x)
        reads = rig.scan(0.4 * k)
        for msg in reads:
            msg.epc = epc if msg.found else ''
        rig.feed(reads, odom_after=0.4 * k + 0.3)
        rig.publish_odom(0.4 * k + 0.3, x)
        assert rig.spin_until(lambda n=k + 1: len(rig.estimates) == n)
    return rig.estimates


def test_a_scan_of_another_tag_starts_a_new_belief(make_rig):
    xs = (0.0, 0.1, 0.2)
    named = _scans_of(make_rig(method='fused'), list(zip(('A1', 'A1', 'B2'), xs,
                                                          strict=True)))
    unnamed = _scans_of(make_rig(method='fused'), [('', x) for x in xs])
    fresh = _scans_of(make_rig(method='fused'), [('B2', xs[2])])

    def estimate(e):
        return e.range, e.bearing, e.range_stddev, e.bearing_stddev
    # the same tag's scans are fused; the other tag's first scan starts afresh
    assert estimate(named[1]) == pytest.approx(estimate(unnamed[1]))
    assert estimate(named[2]) == pytest.approx(estimate(fresh[0]))
    assert named[2].range_stddev > 1.1 * unnamed[2].range_stddev


def test_a_scan_of_two_tags_is_said_and_counted(make_rig):
    rig = make_rig(method='fused')
    _scans_of(rig, [('A1', 0.0), ('B2', 0.1)])
    assert rig.node.health.counters['tag_changes'] == 1
    reads = rig.scan(1.0)
    found = [m for m in reads if m.found]
    for k, msg in enumerate(found):
        msg.epc = 'B2' if k else 'C3'
    rig.publish_odom(0.9, 0.2)
    rig.feed(reads, odom_after=1.3)
    rig.publish_odom(1.3, 0.2)
    assert rig.spin_until(lambda: len(rig.estimates) == 3)
    assert rig.node.health.counters['several_tags'] == 1
    assert rig.node.health.counters['tag_changes'] == 1


def test_the_rssi_offset_learnt_is_in_the_status(make_rig):
    from rfid_core.equivalent_models import rssi_model_for
    rig = make_rig(**{'method': 'fused', 'fusion.use_rssi': True,
                      'fusion.learn_rssi_offset': True, 'fusion.rssi_offset_sigma_db': 6.0})
    assert rig.node._status()[1].endswith('RSSI offset +0.0 +- 6.0 dB')
    predicted = rssi_model_for(rig.node.model).predicted_dbm(
        np.array([TAG[0]]), np.array([TAG[1]]))[0]
    rig.publish_odom(-1.0)
    rig.feed(_rssi_scan(rig, 0.0, lambda i, j: round(predicted[i, j]) - 6.0), odom_after=1.0)
    assert rig.spin_until(lambda: rig.estimates)
    mean, sd = rig.node.estimator.belief.rssi_offset()
    # one scan: its reads are 6 dB weak, give or take where in its cell the tag could be
    assert -8.0 < mean < -2.0 and sd < 3.0
    assert rig.node._status()[1].endswith(f'RSSI offset {mean:+.1f} +- {sd:.1f} dB')


def test_a_calibration_file_replaces_the_sensor_model(make_rig, tmp_path):
    from rfid_core.sensor_model import RangeTableModel
    from rfid_localizer.calibration import write_params_yaml
    good = tmp_path / 'cal.yaml'
    write_params_yaml(good, RangeTableModel(ranges=(0.8, 1.7, 2.6, 3.5)))
    bad = tmp_path / 'bad.yaml'
    bad.write_text('n: {ros__parameters: {model: range_table, angles: [-1.0, 0.0, 1.0]}}\n')
    rig = make_rig(method='grid', calibration_file=str(good))
    assert list(rig.node.model.ranges) == [0.8, 1.7, 2.6, 3.5]
    estimator = rig.node.estimator
    result, = rig.node.set_parameters([Parameter('calibration_file', value=str(bad))])
    assert not result.successful and 'scan plan' in result.reason
    assert rig.node.estimator is estimator
    assert rig.node.set_parameters([Parameter('calibration_file', value='')])[0].successful
    assert list(rig.node.model.ranges) == [1.0, 2.0, 3.0, 4.0]
    # estimates go on with the model now in force
    rig.publish_odom(-1.0)
    rig.feed(rig.scan(0.0), odom_after=1.0)
    assert rig.spin_until(lambda: rig.estimates)


# --- the robot's geometry: the antenna frame, the base frame, the tag pose ---------------

def _listen(rig, msg_type, topic, qos=10) -> list:
    out: list = []
    rig.peer.create_subscription(msg_type, topic, out.append, qos)
    return out


def _scan_estimate(rig, odom_x: float = 0.0):
    rig.publish_odom(-1.0, odom_x)
    rig.feed(rig.scan(0.0))
    rig.publish_odom(1.0, odom_x)
    assert rig.spin_until(lambda: rig.estimates)
    return rig.estimates[-1]


def test_the_antenna_frame_is_a_static_transform_from_the_base(make_rig):
    rig = make_rig(method='grid', **{'antenna.x': 0.2, 'antenna.y': -0.05, 'antenna.yaw': 0.3})
    latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    tf = _listen(rig, TFMessage, '/tf_static', latched)
    ns = rig.node.get_namespace().lstrip('/')
    child = f'{ns}/rfid_antenna'

    def ours():
        return [t for m in tf for t in m.transforms if t.child_frame_id == child]
    assert rig.spin_until(ours)
    t = ours()[-1]
    assert t.header.frame_id == f'{ns}/base_link'
    assert (t.transform.translation.x, t.transform.translation.y) == pytest.approx((0.2, -0.05))
    assert convert.yaw(t.transform.rotation) == pytest.approx(0.3)
    # The grid is drawn in the antenna's frame, where the scans are.
    assert rig.spin_until(lambda: _markers(rig.markers, CELLS_NS))
    cells = [m for m in _markers(rig.markers, CELLS_NS) if m.type == Marker.SPHERE_LIST]
    assert cells[-1].header.frame_id == child


def test_an_antenna_off_the_origin_gives_the_estimate_in_the_base_frame(make_rig):
    here = _scan_estimate(make_rig(method='grid'))
    mount = {'antenna.x': 0.2, 'antenna.y': 0.1, 'antenna.yaw': 0.5}
    there = _scan_estimate(make_rig(method='grid', **mount))
    # The same reads, so the same cell in the antenna's frame, moved onto the base.
    c, s = math.cos(0.5), math.sin(0.5)
    ax, ay = here.position.x, here.position.y
    assert (there.position.x, there.position.y) == pytest.approx(
        (0.2 + c * ax - s * ay, 0.1 + s * ax + c * ay))
    px, py = 0.2 + c * here.range * math.cos(here.bearing) - s * here.range * math.sin(
        here.bearing), 0.1 + s * here.range * math.cos(here.bearing) + c * here.range * math.sin(
        here.bearing)
    assert there.range == pytest.approx(math.hypot(px, py))
    assert there.bearing == pytest.approx(math.atan2(py, px))
    assert there.cell == here.cell
    assert there.bearing_stddev != pytest.approx(here.bearing_stddev)


def test_the_tag_pose_is_in_the_odometry_frame_with_its_covariance(make_rig):
    rig = make_rig(method='grid', **{'antenna.x': 0.1})
    poses = _listen(rig, PoseWithCovarianceStamped, 'rfid/tag_pose')
    e = _scan_estimate(rig, odom_x=1.0)
    assert rig.spin_until(lambda: poses)
    p, = poses
    assert p.header.frame_id == 'odom' and p.header.stamp == e.header.stamp
    assert (p.pose.pose.position.x, p.pose.pose.position.y) == pytest.approx(
        (1.0 + e.position.x, e.position.y))
    cov = np.array(p.pose.covariance).reshape(6, 6)
    assert cov[:2, :2] == pytest.approx(polar_covariance(e.range, e.bearing, e.range_stddev,
                                                         e.bearing_stddev))
    assert cov[2, 2] == 0.0 and cov[5, 5] == convert.UNKNOWN_ORIENTATION_VARIANCE


def test_a_world_frame_from_tf_gives_the_tag_pose_there_too(make_rig):
    rig = make_rig(method='grid', world_frame='/world')
    world = _listen(rig, PoseWithCovarianceStamped, 'rfid/tag_pose/world')
    tf = rig.peer.create_publisher(TFMessage, '/tf', 10)
    # odom sits at (2, 0) in the world, turned a quarter left.
    msg = TFMessage(transforms=[convert.transform('world', 'odom', Pose2D(2.0, 0.0, math.pi / 2),
                                                  rig.node.get_clock().now().to_msg())])
    assert rig.spin_until(lambda: tf.get_subscription_count() > 0)
    tf.publish(msg)
    assert rig.spin_until(lambda: rig.node._world)
    e = _scan_estimate(rig)
    assert rig.spin_until(lambda: world)
    w = world[-1]
    assert w.header.frame_id == 'world'
    assert (w.pose.pose.position.x, w.pose.pose.position.y) == pytest.approx(
        (2.0 - e.position.y, e.position.x))
    cov = np.array(w.pose.covariance).reshape(6, 6)[:2, :2]
    base = polar_covariance(e.range, e.bearing, e.range_stddev, e.bearing_stddev)
    assert cov == pytest.approx(np.array([[base[1, 1], -base[0, 1]], [-base[1, 0], base[0, 0]]]))


def test_without_a_world_frame_nothing_goes_to_the_world_topic(make_rig):
    rig = make_rig(method='grid')
    world = _listen(rig, PoseWithCovarianceStamped, 'rfid/tag_pose/world')
    poses = _listen(rig, PoseWithCovarianceStamped, 'rfid/tag_pose')
    _scan_estimate(rig)
    assert rig.spin_until(lambda: poses)
    assert world == []


def test_a_bad_mount_is_refused_at_runtime(make_rig):
    rig = make_rig(method='grid')
    result, = rig.node.set_parameters([Parameter('antenna.yaw', value=4.0)])
    assert not result.successful
    assert rig.node.mount.yaw == 0.0


def test_odometry_of_a_second_frame_is_refused_and_counted(make_rig):
    """Two sources on one odom topic (wheels and an EKF) would jump the scans' poses."""
    rig = make_rig(method='grid')
    poses = _listen(rig, PoseWithCovarianceStamped, 'rfid/tag_pose')
    rig.publish_odom(0.0, frame='odom')
    assert rig.spin_until(lambda: rig.node._odom.frame == 'odom')
    rig.publish_odom(0.1, x=5.0, frame='odom_ekf')
    assert rig.spin_until(lambda: rig.node.health.counters['wrong_odom_frame'] == 1)
    rig.publish_odom(-1.0, frame='odom')
    rig.feed(rig.scan(0.0))
    rig.publish_odom(1.0, frame='odom')
    assert rig.spin_until(lambda: rig.estimates and poses)
    e, p = rig.estimates[-1], poses[-1]
    # The robot stood at the wheels' origin: the EKF's 5 m never reached the scans.
    assert p.header.frame_id == 'odom'
    assert p.pose.pose.position.x == pytest.approx(e.position.x)
    assert rig.node.health.counters['wrong_odom_frame'] == 1
