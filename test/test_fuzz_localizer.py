"""localizer_node: every subscription callback fed generated messages (see fuzzing.py)."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from fuzzing import (
    build,
    capture,
    check_estimate,
    finite,
    FUZZ,
    is_bad_read,
    now_of,
    odometry,
    problems,
    rfid_reads,
    text,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time

from rfid_core.names import resolve_frame
from rfid_interfaces.msg import RfidRead
from rfid_localizer.localizer_node import LocalizerNode, PARAMS
from rfid_ros import convert
from rfid_ros.testing import spin_until


@pytest.mark.parametrize('method', ['grid', 'fused'])
def test_localizer_reads(context, method):
    """Reads of any shape: the ones the assembler must refuse are counted."""
    node = build(LocalizerNode, 'loc', context, method=method, odom_wait=0.0)
    sent = capture(node.estimate_pub)
    plan = node.model.plan
    now = now_of(node)

    @FUZZ
    @given(st.lists(rfid_reads(plan, now), min_size=1, max_size=30), odometry(now))
    def run(reads, odom):
        for msg in reads:
            before = problems(node)
            node.on_read(msg)
            if is_bad_read(msg, plan):
                assert problems(node) > before
        node.on_odom(odom)
        node.on_timer()
        for e in sent:
            check_estimate(e)
    try:
        run()
    finally:
        node.destroy_node()


def test_localizer_complete_scans_with_any_odometry(context):
    """Whole valid scans, each followed by arbitrary odometry and then by a sound pose of a
    robot standing still: estimates stay sane, and hostile odometry (a stamp far ahead
    included) does not stop them."""
    node = build(LocalizerNode, 'loc', context, odom_wait=0.0)
    sent = capture(node.estimate_pub)
    plan = node.model.plan
    now = now_of(node)
    order = plan.read_order()
    scan_ids = iter(range(1, 10**6))

    @FUZZ
    @given(st.lists(st.booleans(), min_size=plan.n_reads, max_size=plan.n_reads),
           st.lists(odometry(now), min_size=1, max_size=3))
    def run(bits, odoms):
        scan_id = next(scan_ids)
        t = now_of(node)
        for k, (i, j) in enumerate(order):
            msg = RfidRead(scan_id=scan_id, index=k, count=plan.n_reads,
                           intensity_db=float(plan.intensities_db[i]),
                           angle=float(plan.angles[j]), status=RfidRead.STATUS_OK,
                           found=bits[k], rssi=math.nan)
            msg.header.stamp = Time(nanoseconds=int((t + 0.001 * k) * 1e9)).to_msg()
            node.on_read(msg)
        for odom in odoms:
            before = problems(node)
            node.on_odom(odom)
            p, q = odom.pose.pose.position, odom.pose.pose.orientation
            if not finite(p.x, p.y, q.x, q.y, q.z, q.w):
                assert node.health.counters['bad_odom'] > 0 and problems(node) > before
        still = Odometry()
        # In the frame the localizer follows: the first frame seen, which may be any of the
        # hostile ones (a second frame is refused by design).
        still.header.frame_id = node._odom.frame
        still.pose.pose.orientation.w = 1.0
        still.header.stamp = Time(nanoseconds=int((now_of(node) + 0.05) * 1e9)).to_msg()
        node.on_odom(still)
        node.on_timer()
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
    node = build(LocalizerNode, 'loc', context, method='grid', odom_wait=1.0)
    sent = capture(node.estimate_pub)
    plan = node.model.plan
    order = plan.read_order()
    now = now_of(node)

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
        node.on_odom(odom(now - 1.0))
        for scan in scans:
            for msg in scan:
                node.on_read(msg)
        node.on_odom(odom(now + 1.0))
        assert [e.scan_id for e in sent] == [2], 'no estimate for a sound scan with odometry'
    finally:
        node.destroy_node()


def test_localizer_odometry(context):
    """Non-finite odometry poses are counted and ignored."""
    node = build(LocalizerNode, 'loc', context)
    now = now_of(node)

    @FUZZ
    @given(odometry(now))
    def run(msg):
        before = node.health.counters['bad_odom']
        node.on_odom(msg)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        if not finite(p.x, p.y, q.x, q.y, q.z, q.w):
            assert node.health.counters['bad_odom'] == before + 1
    try:
        run()
    finally:
        node.destroy_node()


def test_diagnostics_after_fuzzing_stay_publishable(context):
    """Counters and last problems built from garbage still make a valid DiagnosticArray."""
    node = build(LocalizerNode, 'loc', context)
    peer = Node('diagnostics_peer', namespace=node.get_namespace(), context=context)
    sent: list[DiagnosticArray] = []
    peer.create_subscription(DiagnosticArray, '/diagnostics', sent.append, 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(peer)
    name = f'{node.get_fully_qualified_name().lstrip("/")}: localizer'

    def ours() -> list:
        return [st for msg in sent for st in msg.status if st.name == name]
    try:
        bad = RfidRead(status=200, epc='x' * 100_000)
        node.on_read(bad)
        odom = Odometry()
        odom.pose.pose.position.x = math.nan
        node.on_odom(odom)
        early = RfidRead(count=node.model.plan.n_reads)
        early.header.stamp.sec = -2**31
        node.on_read(early)
        assert spin_until(executor, lambda: peer.count_subscribers('/diagnostics') >= 1
                          and node.count_subscribers('/diagnostics') >= 1, 10.0)
        node.health.publish()
        assert spin_until(executor, ours, 10.0)
        values = {kv.key: kv.value for kv in ours()[-1].values}
        assert values['count.dropped.bad_status'] == '1'
        assert values['count.bad_odom'] == '1'
        assert values['count.dropped.before_epoch'] == '1'
    finally:
        executor.shutdown()
        peer.destroy_node()
        node.destroy_node()


# --- runtime parameter changes ----------------------------------------------------------------

SPECS = {p.name: p for p in PARAMS}
PROBE_TAG = (1.5, 0.3)  # where the probing scan's tag is, in the base frame (m)


def in_range(spec) -> st.SearchStrategy:
    """Values of ``spec``'s type across its whole declared range, edges included."""
    if spec.choices:
        return st.sampled_from(spec.choices)
    if isinstance(spec.default, bool):
        return st.booleans()
    if isinstance(spec.default, str):
        return text
    lo = -1e6 if spec.min is None else spec.min
    hi = 1e6 if spec.max is None else spec.max
    number = st.one_of(st.sampled_from([lo, hi]), st.floats(lo, hi))
    if isinstance(spec.default, tuple):
        return st.lists(number, min_size=1, max_size=6)
    return number


def probe(node, sent: list) -> None:
    """A complete scan of the tag at PROBE_TAG, a second in the past, the robot standing
    still before and after it (odometry sent first, so that no wait is needed): every
    configuration must answer it with one estimate."""
    plan = node.model.plan
    code = node.model.p_found(np.array([PROBE_TAG[0]]), np.array([PROBE_TAG[1]]))[0] > 0.5
    now = now_of(node)
    before = len(sent)
    # A base-pointed scan begins turned to its first angle and ends back at its heading.
    first = plan.angles[plan.read_order()[0][1]] if node.params['base_pointing'] else 0.0
    for dt, yaw in ((-1.5, first), (-1.0, first), (-0.978, 0.0), (-0.9, 0.0)):
        odom = Odometry()
        odom.pose.pose.orientation = convert.quaternion(yaw)
        odom.header.stamp = Time(nanoseconds=int((now + dt) * 1e9)).to_msg()
        node.on_odom(odom)
    scan_id = node.health.counters['estimates'] + 10_000
    for k, (i, j) in enumerate(plan.read_order()):
        msg = RfidRead(scan_id=scan_id, index=k, count=plan.n_reads,
                       intensity_db=float(plan.intensities_db[i]), angle=float(plan.angles[j]),
                       status=RfidRead.STATUS_OK, found=bool(code[i, j]), rssi=math.nan)
        msg.header.stamp = Time(nanoseconds=int((now - 1.0 + 0.001 * k) * 1e9)).to_msg()
        node.on_read(msg)
    node.on_timer()
    assert len(sent) == before + 1, node.health.last_problem
    e = sent[-1]
    check_estimate(e)
    assert e.scan_id == scan_id and len(e.code) == plan.n_reads
    assert e.method == node.params['method'] and e.header.frame_id == resolve_frame(
        node.params['frame_id'], node.get_namespace())


@pytest.mark.parametrize('method', ['grid', 'fused'])
def test_localizer_runtime_parameter_changes(context, method):
    """Any parameter set to any value of its declared range: accepted and in effect (the
    node reports the value and still estimates with it), or refused with a reason and
    nothing changed; never an exception, never a node that stops estimating."""
    node = build(LocalizerNode, 'loc', context, method=method)
    sent = capture(node.estimate_pub)
    defaults = [Parameter(p.name, value=list(p.default) if isinstance(p.default, tuple)
                          else p.default) for p in PARAMS if not p.read_only]
    outcomes = {'accepted': 0, 'refused': 0}

    @settings(FUZZ, max_examples=min(FUZZ.max_examples, 60))
    @given(st.sampled_from(sorted(SPECS)).flatmap(
        lambda name: st.tuples(st.just(name), in_range(SPECS[name]))))
    def run(change):
        name, value = change
        before = dict(node.params.values)
        result, = node.set_parameters([Parameter(name, value=value)])
        if result.successful:
            outcomes['accepted'] += 1
            assert node.params[name] == value and node.get_parameter(name).value == value
        else:
            outcomes['refused'] += 1
            assert result.reason
            assert node.params.values == before
        probe(node, sent)
        assert node.set_parameters_atomically(defaults).successful
    try:
        run()
        assert outcomes['accepted'] and outcomes['refused']
    finally:
        node.destroy_node()
