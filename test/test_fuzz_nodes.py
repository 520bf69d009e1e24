"""Every subscription callback of the four nodes, fed generated messages.

Each node is built in process with a private Context and its callbacks are called directly
(no spinning): hypothesis generates messages over every field (NaN, infinities, huge and
negative floats, integers out of the node's ranges, empty and huge strings, arrays of any
length, stamps at zero, far in the past and in the future, nanoseconds past one second). For
every message: no exception escapes the callback, whatever the node publishes in response is
finite and within the contract, and input the node must refuse is counted.

The runs are derandomized, so CI sees the same examples every time; RFID_FUZZ_EXAMPLES=2000
runs more of them.
"""

from __future__ import annotations

from collections.abc import Callable
import math
import os

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
import pytest
from rclpy.parameter import Parameter
from rclpy.time import Time
from std_msgs.msg import Float64

from rfid_interfaces.msg import MotionCommand, RfidRead, TargetEstimate
from rfid_localizer.localizer_node import LocalizerNode
from rfid_mpc_planner.planner_node import PlannerNode
from rfid_reader_driver.reader_node import ReaderNode
from wmr_sim.wmr_sim_node import WmrSimNode

# RFID_FUZZ_EXAMPLES raises the count for a longer local run.
FUZZ = settings(max_examples=int(os.environ.get('RFID_FUZZ_EXAMPLES', '100')), deadline=None,
                derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# --- strategies ------------------------------------------------------------------------------

SPECIAL = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324, 1e-300)
floats64 = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True),
                     st.floats(-10.0, 10.0))
floats32 = st.one_of(st.sampled_from(SPECIAL[:5]),
                     st.floats(allow_nan=True, allow_infinity=True, width=32),
                     st.floats(-10.0, 10.0, width=32))
text = st.one_of(st.just(''), st.text(max_size=20), st.just('x' * 100_000),
                 st.just('\x00\xff\u202e'), st.just('base_link'), st.just('map'))
uint8 = st.integers(0, 2**8 - 1)
uint16 = st.one_of(st.integers(0, 20), st.integers(0, 2**16 - 1))
uint32 = st.one_of(st.integers(0, 5), st.integers(0, 2**32 - 1))
int32 = st.integers(-2**31, 2**31 - 1)


def _now(node) -> float:
    return node.get_clock().now().nanoseconds * 1e-9


def stamps(now: float) -> st.SearchStrategy[tuple[int, int]]:
    """(sec, nanosec): around ``now``, zero, far past and future, nanosec out of range."""
    near = st.floats(-30.0, 30.0).map(lambda d: now + d)
    seconds = st.one_of(near, st.just(0.0), st.just(now - 1e6), st.just(now + 1e6))

    def split(t: float) -> tuple[int, int]:
        sec = int(math.floor(t))
        return max(-2**31, min(2**31 - 1, sec)), int((t - math.floor(t)) * 1e9) % 10**9
    arbitrary = st.tuples(int32, st.integers(0, 2**32 - 1))
    return st.one_of(seconds.map(split), arbitrary)


def set_stamp(header_or_time, value: tuple[int, int]) -> None:
    target = getattr(header_or_time, 'stamp', header_or_time)
    target.sec, target.nanosec = value


@st.composite
def poses(draw, msg) -> None:
    """Fill a geometry_msgs/Pose: finite unit quaternions mostly, any numbers otherwise."""
    msg.position.x, msg.position.y, msg.position.z = (draw(floats64) for _ in range(3))
    if draw(st.booleans()):
        yaw = draw(st.floats(-10.0, 10.0))
        msg.orientation.z, msg.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    else:
        o = msg.orientation
        o.x, o.y, o.z, o.w = (draw(floats64) for _ in range(4))


@st.composite
def odometry(draw, now: float) -> Odometry:
    msg = Odometry()
    set_stamp(msg.header, draw(stamps(now)))
    msg.header.frame_id = draw(text)
    msg.child_frame_id = draw(text)
    draw(poses(msg.pose.pose))
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z = (draw(floats64) for _ in range(3))
    t.angular.x, t.angular.y, t.angular.z = (draw(floats64) for _ in range(3))
    if draw(st.booleans()):
        t.linear.x = t.linear.y = t.angular.z = 0.0  # standing still
    if draw(st.booleans()):
        msg.pose.covariance = [draw(floats64)] * 36
    return msg


@st.composite
def pose_stamped(draw, now: float) -> PoseStamped:
    msg = PoseStamped()
    set_stamp(msg.header, draw(stamps(now)))
    msg.header.frame_id = draw(text)
    draw(poses(msg.pose))
    return msg


@st.composite
def rfid_reads(draw, plan, now: float) -> RfidRead:
    """A plausible read of ``plan`` with any field replaced by garbage now and then."""
    index = draw(st.integers(0, plan.n_reads - 1))
    i, j = plan.read_order()[index]
    msg = RfidRead(scan_id=draw(st.integers(0, 3)), index=index, count=plan.n_reads,
                   intensity_db=float(plan.intensities_db[i]), angle=float(plan.angles[j]),
                   status=RfidRead.STATUS_OK, found=draw(st.booleans()), rssi=math.nan)
    set_stamp(msg.header, draw(stamps(now)))
    garbage = {
        'scan_id': uint32, 'index': uint16, 'count': uint16, 'intensity_db': floats32,
        'angle': floats32, 'status': uint8, 'epc': text, 'rssi': floats32, 'error': text,
    }
    for field in draw(st.sets(st.sampled_from(sorted(garbage)), max_size=3)):
        setattr(msg, field, draw(garbage[field]))
    msg.header.frame_id = draw(text)
    return msg


@st.composite
def estimates(draw, now: float) -> TargetEstimate:
    msg = TargetEstimate()
    set_stamp(msg.header, draw(stamps(now)))
    set_stamp(msg.scan_start, draw(stamps(now)))
    msg.header.frame_id = draw(text)
    msg.scan_id = draw(uint32)
    msg.found = draw(st.booleans())
    plausible = draw(st.booleans())
    if plausible:
        msg.range = draw(st.floats(0.0, 6.0))
        msg.bearing = draw(st.floats(-math.pi, math.pi))
        msg.range_stddev = draw(st.floats(0.0, 2.0))
        msg.bearing_stddev = draw(st.floats(0.0, 2.0))
        msg.range_lower = draw(st.one_of(st.just(math.nan), st.floats(0.0, msg.range)))
    else:
        msg.range, msg.bearing, msg.range_stddev, msg.bearing_stddev, msg.range_lower = (
            draw(floats64) for _ in range(5))
    msg.position.x, msg.position.y, msg.position.z = (draw(floats64) for _ in range(3))
    msg.code = draw(st.lists(st.booleans(), max_size=40))
    msg.cell = draw(int32)
    msg.exact = draw(st.booleans())
    msg.method = draw(text)
    return msg


@st.composite
def motion_commands(draw, now: float) -> MotionCommand:
    msg = MotionCommand()
    set_stamp(msg.header, draw(stamps(now)))
    msg.header.frame_id = draw(text)
    msg.mode = draw(st.one_of(st.sampled_from([MotionCommand.MOVE, MotionCommand.STOP]), uint8))
    if draw(st.booleans()):
        msg.heading = draw(st.floats(-math.pi, math.pi))
        msg.distance = draw(st.floats(0.0, 3.0))
        msg.duration = draw(st.floats(0.01, 30.0))
    else:
        msg.heading, msg.distance, msg.duration = (
            draw(st.one_of(floats64, st.floats(-4.0, 4.0))) for _ in range(3))
    msg.next_heading, msg.next_distance, msg.cost = (draw(floats64) for _ in range(3))
    msg.scan_id = draw(uint32)
    msg.reason = draw(text)
    return msg


# --- what the nodes may publish --------------------------------------------------------------

def capture(publisher) -> list:
    """Record every message ``publisher`` publishes (it still publishes them)."""
    sent: list = []
    original = publisher.publish

    def publish(msg) -> None:
        sent.append(msg)
        original(msg)
    publisher.publish = publish
    return sent


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def check_command(cmd: MotionCommand) -> None:
    assert cmd.mode in (MotionCommand.MOVE, MotionCommand.STOP)
    if cmd.mode == MotionCommand.MOVE:
        assert _finite(cmd.heading, cmd.distance, cmd.duration), cmd
        assert -math.pi <= cmd.heading <= math.pi, cmd
        assert cmd.distance >= 0.0, cmd
        assert cmd.duration > 0.0, cmd


def check_estimate(e: TargetEstimate) -> None:
    if e.found:
        assert _finite(e.range, e.bearing, e.range_stddev, e.bearing_stddev,
                       e.position.x, e.position.y, e.position.z), e
        assert e.range >= 0.0 and e.range_stddev >= 0.0 and e.bearing_stddev >= 0.0, e


def check_odometry(o: Odometry) -> None:
    p, q, t = o.pose.pose.position, o.pose.pose.orientation, o.twist.twist
    assert _finite(p.x, p.y, p.z, q.x, q.y, q.z, q.w, t.linear.x, t.linear.y, t.angular.z), o
    assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, rel_tol=1e-9)


def check_read(r: RfidRead, plan) -> None:
    assert r.status in (RfidRead.STATUS_OK, RfidRead.STATUS_FAILED)
    assert r.count == plan.n_reads and 0 <= r.index < r.count
    assert _finite(r.intensity_db, r.angle)
    assert not (r.found and r.status == RfidRead.STATUS_FAILED)


def problems(node) -> int:
    return sum(node.health.counters.values())


_count = 0


def _namespace(kind: str) -> str:
    global _count
    _count += 1
    return f'/t_fuzz_{kind}_{os.getpid()}_{_count}'


def _params(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def _build(make: Callable, kind: str, context, **params):
    return make(namespace=_namespace(kind), context=context,
                parameter_overrides=_params(**params))


# --- localizer_node --------------------------------------------------------------------------

def _is_bad_read(msg: RfidRead, plan) -> bool:
    if msg.status not in (RfidRead.STATUS_OK, RfidRead.STATUS_FAILED):
        return True
    if not _finite(msg.intensity_db, msg.angle):
        return True
    return msg.count != plan.n_reads or msg.index >= msg.count


@pytest.mark.parametrize('method', ['grid', 'fused'])
def test_localizer_reads(context, method):
    """Reads of any shape: the ones the assembler must refuse are counted."""
    node = _build(LocalizerNode, 'loc', context, method=method, odom_wait=0.0)
    sent = capture(node._pub)
    plan = node.model.plan
    now = _now(node)

    @FUZZ
    @given(st.lists(rfid_reads(plan, now), min_size=1, max_size=30), odometry(now))
    def run(reads, odom):
        for msg in reads:
            a = node.assembler
            before = sum(a.dropped.values()) + problems(node)
            node._on_read(msg)
            if _is_bad_read(msg, plan):
                assert sum(a.dropped.values()) + problems(node) > before
        node._on_odom(odom)
        node._expire()
        for e in sent:
            check_estimate(e)
    try:
        run()
    finally:
        node.destroy_node()


def test_localizer_complete_scans_with_any_odometry(context):
    """Whole valid scans, each followed by arbitrary odometry: estimates stay sane."""
    node = _build(LocalizerNode, 'loc', context, odom_wait=0.0)
    sent = capture(node._pub)
    plan = node.model.plan
    now = _now(node)
    order = plan.read_order()
    scan_ids = iter(range(1, 10**6))

    @FUZZ
    @given(st.lists(st.booleans(), min_size=plan.n_reads, max_size=plan.n_reads),
           st.lists(odometry(now), min_size=1, max_size=3))
    def run(bits, odoms):
        scan_id = next(scan_ids)
        t = _now(node)
        for k, (i, j) in enumerate(order):
            msg = RfidRead(scan_id=scan_id, index=k, count=plan.n_reads,
                           intensity_db=float(plan.intensities_db[i]),
                           angle=float(plan.angles[j]), status=RfidRead.STATUS_OK,
                           found=bits[k], rssi=math.nan)
            msg.header.stamp = Time(nanoseconds=int((t + 0.001 * k) * 1e9)).to_msg()
            node._on_read(msg)
        for odom in odoms:
            before = problems(node)
            node._on_odom(odom)
            p, q = odom.pose.pose.position, odom.pose.pose.orientation
            if not _finite(p.x, p.y, q.x, q.y, q.z, q.w):
                assert node.health.counters['bad_odom'] > 0 and problems(node) > before
        node._drain()
        for e in sent:
            check_estimate(e)
    try:
        run()
        assert node.health.counters['estimates'] > 0
    finally:
        node.destroy_node()


@pytest.mark.parametrize('where', ['earlier_scan', 'same_scan'])
def test_localizer_survives_one_read_stamped_in_the_future(context, where):
    """A single read with a corrupt (future) stamp must not stop the estimates for good."""
    node = _build(LocalizerNode, 'loc', context, method='grid', odom_wait=1.0)
    sent = capture(node._pub)
    plan = node.model.plan
    order = plan.read_order()
    now = _now(node)

    def read(scan_id: int, k: int, t: float) -> RfidRead:
        i, j = order[k]
        msg = RfidRead(scan_id=scan_id, index=k, count=plan.n_reads,
                       intensity_db=float(plan.intensities_db[i]), angle=float(plan.angles[j]),
                       status=RfidRead.STATUS_OK, found=k < 3, rssi=math.nan)
        msg.header.stamp = Time(nanoseconds=int(t * 1e9)).to_msg()
        return msg

    def odom(t: float) -> Odometry:
        msg = Odometry()
        msg.header.stamp = Time(nanoseconds=int(t * 1e9)).to_msg()
        msg.pose.pose.orientation.w = 1.0
        return msg
    try:
        # One corrupt stamp: in a scan that never completes, or in a complete scan before.
        scans = [[read(1, 0, now + 1e6)]] if where == 'earlier_scan' else [
            [read(1, k, now + (1e6 if k == 5 else 0.001 * k)) for k in range(plan.n_reads)]]
        scans.append([read(2, k, now + 0.1 + 0.001 * k) for k in range(plan.n_reads)])
        node._on_odom(odom(now - 1.0))
        for scan in scans:
            for msg in scan:
                node._on_read(msg)
        node._on_odom(odom(now + 1.0))
        assert [e.scan_id for e in sent] == [2], 'no estimate for a sound scan with odometry'
    finally:
        node.destroy_node()


def test_localizer_odometry(context):
    """Non-finite odometry poses are counted and ignored."""
    node = _build(LocalizerNode, 'loc', context)
    now = _now(node)

    @FUZZ
    @given(odometry(now))
    def run(msg):
        before = node.health.counters['bad_odom']
        node._on_odom(msg)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        if not _finite(p.x, p.y, q.x, q.y, q.z, q.w):
            assert node.health.counters['bad_odom'] == before + 1
    try:
        run()
    finally:
        node.destroy_node()


# --- planner_node ----------------------------------------------------------------------------

def _bad_estimate(msg: TargetEstimate) -> bool:
    if not msg.found:
        return False
    if not _finite(msg.range, msg.bearing, msg.range_stddev, msg.bearing_stddev):
        return True
    return (msg.range < 0.0 or msg.range_stddev < 0.0 or msg.bearing_stddev < 0.0
            or abs(msg.bearing) > math.pi + 1e-6)


@pytest.mark.parametrize('mode', ['paper', 'free', 'robust'])
def test_planner_estimates(context, mode):
    """Any estimate: refused ones are counted and command nothing, the rest command safe
    windows."""
    node = _build(PlannerNode, 'plan', context, mode=mode)
    sent = capture(node._pub)
    paths = capture(node._plan_pub)
    now = _now(node)

    @FUZZ
    @given(estimates(now))
    def run(msg):
        # Every example meets a planner ready for its next window.
        node._begin(None)
        node._ready_at = -math.inf
        before = node.health.counters['bad_estimates']
        del sent[:]
        node._on_estimate(msg)
        if _bad_estimate(msg):
            assert node.health.counters['bad_estimates'] == before + 1
            assert not sent
        for cmd in sent:
            check_command(cmd)
        for path in paths:
            for pose in path.poses:
                p, q = pose.pose.position, pose.pose.orientation
                assert _finite(p.x, p.y, q.z, q.w)
        del paths[:]
    try:
        run()
        assert node.health.counters['move_commands'] > 0
    finally:
        node.destroy_node()


@st.composite
def diagnostic_arrays(draw, names) -> DiagnosticArray:
    msg = DiagnosticArray()
    for _ in range(draw(st.integers(0, 4))):
        status = DiagnosticStatus()
        status.level = bytes([draw(st.one_of(st.sampled_from([2, 0, 1, 3]), uint8))])  # 2: ERROR
        status.name = draw(st.one_of(st.sampled_from(names), text))
        status.message = draw(text)
        status.hardware_id = draw(text)
        status.values = [KeyValue(key=draw(text), value=draw(text))
                         for _ in range(draw(st.integers(0, 3)))]
        msg.status.append(status)
    return msg


def test_planner_diagnostics_and_estimates(context):
    """/diagnostics of any shape between estimates: a watched ERROR holds the approach, and a
    holding planner never commands a MOVE."""
    node = _build(PlannerNode, 'plan', context)
    if not hasattr(node, '_on_diagnostics'):
        node.destroy_node()
        pytest.skip('this planner_node watches no /diagnostics')
    sent = capture(node._pub)
    now = _now(node)
    names = list(node.params['fault_statuses'])

    @FUZZ
    @given(st.lists(st.one_of(diagnostic_arrays(names), estimates(now)), min_size=1,
                    max_size=6))
    def run(msgs):
        node._begin(None)
        node._ready_at = -math.inf
        for msg in msgs:
            holding = node.watchdog.holding
            del sent[:]
            if isinstance(msg, DiagnosticArray):
                node._on_diagnostics(msg)
            else:
                node._on_estimate(msg)
                if holding:
                    # A planner holding on a fault never moves the robot.
                    assert all(c.mode == MotionCommand.STOP for c in sent), sent
                    held.append(msg)
            for cmd in sent:
                check_command(cmd)
    held: list[TargetEstimate] = []
    try:
        run()
        assert node.health.counters['fault_statuses'] > 0 and held
    finally:
        node.destroy_node()


# --- wmr_sim_node ----------------------------------------------------------------------------

def _refused(msg: MotionCommand, node) -> bool:
    if msg.mode == MotionCommand.STOP:
        return False
    if msg.mode != MotionCommand.MOVE:
        return True
    stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    if node.sim_time - stamp > node.params['max_command_age']:
        return True
    if not (math.isfinite(msg.duration) and 0.0 < msg.duration <= node.params['max_window']):
        return True
    return (not _finite(msg.heading, msg.distance) or msg.distance < 0.0
            or abs(msg.heading) > math.pi + 1e-9)


def test_wmr_sim_commands(context):
    """Commands of any shape: the base counts each one it refuses, executes the rest and its
    odometry stays finite."""
    node = _build(WmrSimNode, 'sim', context, rate_hz=1000.0)
    odoms = capture(node._odom_pub)
    truths = capture(node._truth_pub)

    @FUZZ
    @given(st.lists(st.tuples(motion_commands(node.sim_time), st.booleans()), min_size=1,
                    max_size=5), st.integers(1, 50))
    def run(cmds, ticks):
        for msg, fresh in cmds:
            if fresh:
                # Stamped now in simulated time (the generated stamps age as the base ticks).
                msg.header.stamp = node._stamp()
            before = node.health.counters['rejected_commands']
            moves = node.health.counters['move_commands']
            node._on_command(msg)
            refused = _refused(msg, node)
            assert node.health.counters['rejected_commands'] == before + int(refused)
            if msg.mode == MotionCommand.MOVE and not refused:
                assert node.health.counters['move_commands'] == moves + 1
        for _ in range(ticks):
            node._tick()
        for o in odoms:
            check_odometry(o)
        for t in truths:
            p, q = t.pose.position, t.pose.orientation
            assert _finite(p.x, p.y, q.z, q.w)
        del odoms[:], truths[:]
    try:
        run()
        assert node.health.counters['move_commands'] > 0
    finally:
        node.destroy_node()


# --- reader_node -----------------------------------------------------------------------------

def _truth(x: float = 0.0, y: float = 0.0) -> PoseStamped:
    msg = PoseStamped()
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.w = 1.0
    return msg


def _ticks(node, n: int) -> None:
    for _ in range(n):
        node._tick()


def test_reader_odometry_and_truth(context):
    """Odometry and ground truth of any shape between ticks: reads stay within the plan."""
    node = _build(ReaderNode, 'reader', context, read_period=10.0)
    reads = capture(node._pub)
    plan = node.scanner.plan
    now = _now(node)

    @FUZZ
    @given(st.lists(st.one_of(odometry(now), pose_stamped(now)), min_size=1, max_size=4),
           st.integers(1, 14))
    def run(msgs, ticks):
        for msg in msgs:
            if isinstance(msg, Odometry):
                before = node.health.counters['bad_odom']
                node._on_odom(msg)
                t = msg.twist.twist
                if not _finite(t.linear.x, t.linear.y, t.angular.z):
                    assert node.health.counters['bad_odom'] == before + 1
            else:
                before = node.health.counters['bad_truth']
                node._on_truth(msg)
                p, q = msg.pose.position, msg.pose.orientation
                if not _finite(p.x, p.y, q.x, q.y, q.z, q.w):
                    assert node.health.counters['bad_truth'] == before + 1
        _ticks(node, ticks)
        for r in reads:
            check_read(r, plan)
        del reads[:]
    try:
        run()
        assert node.health.counters['reads'] > 0
    finally:
        node.destroy_node()


def test_reader_pan_antenna_state(context):
    """Antenna states of any value: non-finite ones are counted, pan commands stay angles."""
    node = _build(ReaderNode, 'reader', context, read_period=10.0, pointing='pan',
                  scan_when_still=False, pan_timeout=0.01)
    reads = capture(node._pub)
    pans = capture(node._pan_pub)
    plan = node.scanner.plan

    @FUZZ
    @given(st.lists(st.one_of(floats64, st.sampled_from([float(a) for a in plan.angles])),
                    min_size=1, max_size=4), st.integers(1, 14))
    def run(states, ticks):
        node._on_truth(_truth())  # the simulated reader reads once it knows where it is
        for value in states:
            before = node.health.counters['bad_antenna_state']
            node._on_antenna(Float64(data=value))
            if not math.isfinite(value):
                assert node.health.counters['bad_antenna_state'] == before + 1
            _ticks(node, ticks)
        for r in reads:
            check_read(r, plan)
        for cmd in pans:
            assert math.isfinite(cmd.data) and abs(cmd.data) <= math.pi
        del reads[:], pans[:]
    try:
        run()
        assert node.health.counters['reads'] > 0
    finally:
        node.destroy_node()


def test_reader_base_pointing(context):
    """Odometry and foreign commands with base pointing: the turns the reader commands are
    safe MOVEs."""
    node = _build(ReaderNode, 'reader', context, read_period=10.0, pointing='base',
                  pan_timeout=0.01, base_scan_pause=0.0)
    reads = capture(node._pub)
    turns = capture(node._cmd_pub)
    plan = node.scanner.plan
    now = _now(node)

    @FUZZ
    @given(st.lists(st.one_of(odometry(now), motion_commands(now)), min_size=1, max_size=4),
           st.integers(1, 14))
    def run(msgs, ticks):
        node._on_truth(_truth())
        for msg in msgs:
            if isinstance(msg, Odometry):
                node._on_odom(msg)
            else:
                before = node.health.counters['bad_commands']
                node._on_command(msg)
                bad = not (math.isfinite(msg.duration) and msg.duration > 0.0)
                if msg.mode == MotionCommand.MOVE and bad:
                    assert node.health.counters['bad_commands'] == before + 1
            _ticks(node, ticks)
        for r in reads:
            check_read(r, plan)
        for cmd in turns:
            check_command(cmd)
        del reads[:], turns[:]
    try:
        run()
        assert node.health.counters['base_turns'] > 0
    finally:
        node.destroy_node()


def test_diagnostics_after_fuzzing_stay_publishable(context):
    """Counters and last problems built from garbage still make a valid DiagnosticArray."""
    node = _build(LocalizerNode, 'loc', context)
    sent = capture(node.health._pub)
    try:
        bad = RfidRead(status=200, epc='x' * 100_000)
        node._on_read(bad)
        odom = Odometry()
        odom.pose.pose.position.x = math.nan
        node._on_odom(odom)
        node.health.publish()
        msg, = sent
        assert isinstance(msg, DiagnosticArray)
        values = {kv.key: kv.value for kv in msg.status[0].values}
        assert values['count.dropped.bad_status'] == '1'
        assert values['count.bad_odom'] == '1'
    finally:
        node.destroy_node()
