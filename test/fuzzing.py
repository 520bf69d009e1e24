"""Strategies and checks of the node fuzz tests (test_fuzz_*.py): every subscription
callback of the four nodes, fed generated messages.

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

from geometry_msgs.msg import PoseStamped
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter

from rfid_interfaces.msg import MotionCommand, MotionResult, RfidRead, TargetEstimate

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


def now_of(node) -> float:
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


@st.composite
def motion_results(draw, now: float, scan_ids: st.SearchStrategy[int] = uint32
                   ) -> MotionResult:
    """A MotionResult of any shape: well formed (status and its reason, finite executed
    values) or not (any byte, NaN, negative elapsed); its scan_id from ``scan_ids``."""
    msg = MotionResult()
    set_stamp(msg.header, draw(stamps(now)))
    set_stamp(msg.command_stamp, draw(stamps(now)))
    msg.header.frame_id = draw(text)
    if draw(st.booleans()):
        msg.status, msg.reason = draw(st.sampled_from([
            (MotionResult.STATUS_DONE, MotionResult.REASON_NONE),
            (MotionResult.STATUS_REFUSED, MotionResult.REASON_INVALID)] + [
            (MotionResult.STATUS_ABORTED, r) for r in (
                MotionResult.REASON_STOP, MotionResult.REASON_REPLACED,
                MotionResult.REASON_DURATION, MotionResult.REASON_ODOM_STALE,
                MotionResult.REASON_COMMANDER_LOST, MotionResult.REASON_SHUTDOWN)]))
        msg.executed_turn = draw(st.floats(-math.pi, math.pi))
        msg.executed_distance = draw(st.floats(-0.1, 3.0))
        msg.elapsed = draw(st.floats(0.0, 30.0))
    else:
        msg.status, msg.reason = draw(uint8), draw(uint8)
        msg.executed_turn, msg.executed_distance, msg.elapsed = (
            draw(floats64) for _ in range(3))
    msg.heading, msg.distance, msg.duration = (draw(floats64) for _ in range(3))
    msg.scan_id = draw(scan_ids)
    msg.message = draw(text)
    return msg


# The statuses a MotionResult is published with and the reasons each may carry, as its
# interface (MotionResult.msg) says: DONE with NONE, REFUSED with INVALID, ABORTED with any
# other reason the interface defines.
R = MotionResult
ABORT_REASONS = (R.REASON_STOP, R.REASON_REPLACED, R.REASON_DURATION, R.REASON_ODOM_STALE,
                 R.REASON_COMMANDER_LOST, R.REASON_SHUTDOWN, R.REASON_SAFETY_STOP,
                 R.REASON_ODOM_JUMP, R.REASON_NOT_FOLLOWING, R.REASON_NO_BASE)
REASONS_OF = {R.STATUS_DONE: (R.REASON_NONE,), R.STATUS_REFUSED: (R.REASON_INVALID,),
              R.STATUS_ABORTED: ABORT_REASONS}
FLAWS = ('status', 'reason', 'not_finite', 'negative_elapsed')


@st.composite
def labelled_motion_results(draw, now: float, scan_ids: st.SearchStrategy[int] = uint32
                            ) -> tuple[MotionResult, bool]:
    """A MotionResult and whether it is well formed, known by construction: a well-formed
    one has a status of the interface with a reason that status carries and finite executed
    values (elapsed >= 0); a malformed one is such a report given one flaw or more (a status
    byte the interface has not, a reason its status does not carry, a non-finite executed
    value, a negative elapsed time)."""
    msg = draw(motion_results(now, scan_ids))
    msg.status = draw(st.sampled_from(sorted(REASONS_OF)))
    msg.reason = draw(st.sampled_from(REASONS_OF[msg.status]))
    msg.executed_turn = draw(st.floats(-math.pi, math.pi))
    msg.executed_distance = draw(st.floats(-0.1, 3.0))
    msg.elapsed = draw(st.floats(0.0, 30.0))
    flaws = draw(st.sets(st.sampled_from(FLAWS)))
    if 'status' in flaws:
        msg.status = draw(uint8.filter(lambda b: b not in REASONS_OF))
    if 'reason' in flaws:
        msg.reason = draw(uint8.filter(lambda b: b not in REASONS_OF.get(msg.status, ())))
    if 'not_finite' in flaws:
        field = draw(st.sampled_from(['executed_turn', 'executed_distance', 'elapsed']))
        setattr(msg, field, draw(st.sampled_from([math.nan, math.inf, -math.inf])))
    if 'negative_elapsed' in flaws:
        msg.elapsed = -draw(st.floats(5e-324, 1e308))
    return msg, not flaws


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


def finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def check_command(cmd: MotionCommand) -> None:
    assert cmd.mode in (MotionCommand.MOVE, MotionCommand.STOP)
    if cmd.mode == MotionCommand.MOVE:
        assert finite(cmd.heading, cmd.distance, cmd.duration), cmd
        assert -math.pi <= cmd.heading <= math.pi, cmd
        assert cmd.distance >= 0.0, cmd
        assert cmd.duration > 0.0, cmd


def check_estimate(e: TargetEstimate) -> None:
    if e.found:
        assert finite(e.range, e.bearing, e.range_stddev, e.bearing_stddev,
                       e.position.x, e.position.y, e.position.z), e
        assert e.range >= 0.0 and e.range_stddev >= 0.0 and e.bearing_stddev >= 0.0, e


def check_odometry(o: Odometry) -> None:
    p, q, t = o.pose.pose.position, o.pose.pose.orientation, o.twist.twist
    assert finite(p.x, p.y, p.z, q.x, q.y, q.z, q.w, t.linear.x, t.linear.y, t.angular.z), o
    assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, rel_tol=1e-9)


def check_read(r: RfidRead, plan) -> None:
    assert r.status in (RfidRead.STATUS_OK, RfidRead.STATUS_FAILED)
    assert r.count == plan.n_reads and 0 <= r.index < r.count
    assert finite(r.intensity_db, r.angle)
    assert not (r.found and r.status == RfidRead.STATUS_FAILED)


def problems(node) -> int:
    return sum(node.health.counters.values())


_count = 0


def namespace(kind: str) -> str:
    global _count
    _count += 1
    return f'/t_fuzz_{kind}_{os.getpid()}_{_count}'


def params(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def build(make: Callable, kind: str, context, **values):
    return make(namespace=namespace(kind), context=context,
                parameter_overrides=params(**values))


# --- localizer_node --------------------------------------------------------------------------

def is_bad_read(msg: RfidRead, plan) -> bool:
    if msg.status not in (RfidRead.STATUS_OK, RfidRead.STATUS_FAILED):
        return True
    if not finite(msg.intensity_db, msg.angle):
        return True
    return msg.count != plan.n_reads or msg.index >= msg.count
