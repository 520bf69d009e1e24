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
)
from hypothesis import given
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
import pytest
from rclpy.time import Time

from rfid_interfaces.msg import RfidRead
from rfid_localizer.localizer_node import LocalizerNode


@pytest.mark.parametrize('method', ['grid', 'fused'])
def test_localizer_reads(context, method):
    """Reads of any shape: the ones the assembler must refuse are counted."""
    node = build(LocalizerNode, 'loc', context, method=method, odom_wait=0.0)
    sent = capture(node._pub)
    plan = node.model.plan
    now = now_of(node)

    @FUZZ
    @given(st.lists(rfid_reads(plan, now), min_size=1, max_size=30), odometry(now))
    def run(reads, odom):
        for msg in reads:
            a = node.assembler
            before = sum(a.dropped.values()) + problems(node)
            node._on_read(msg)
            if is_bad_read(msg, plan):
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
    node = build(LocalizerNode, 'loc', context, odom_wait=0.0)
    sent = capture(node._pub)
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
            node._on_read(msg)
        for odom in odoms:
            before = problems(node)
            node._on_odom(odom)
            p, q = odom.pose.pose.position, odom.pose.pose.orientation
            if not finite(p.x, p.y, q.x, q.y, q.z, q.w):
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
    node = build(LocalizerNode, 'loc', context, method='grid', odom_wait=1.0)
    sent = capture(node._pub)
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
    node = build(LocalizerNode, 'loc', context)
    now = now_of(node)

    @FUZZ
    @given(odometry(now))
    def run(msg):
        before = node.health.counters['bad_odom']
        node._on_odom(msg)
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
