"""reader_node: every subscription callback fed generated messages (see fuzzing.py)."""

from __future__ import annotations

import math

from fuzzing import (
    build,
    capture,
    check_command,
    check_read,
    finite,
    floats64,
    FUZZ,
    motion_commands,
    now_of,
    odometry,
    pose_stamped,
)
from geometry_msgs.msg import PoseStamped
from hypothesis import given
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from std_msgs.msg import Float64

from rfid_interfaces.msg import MotionCommand
from rfid_reader_driver.arbitration import MAX_WINDOW, STAMP_LEAD
from rfid_reader_driver.reader_node import ReaderNode
from rfid_ros import convert


def _truth(x: float = 0.0, y: float = 0.0) -> PoseStamped:
    msg = PoseStamped()
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.w = 1.0
    return msg


def _ticks(node, n: int) -> None:
    for _ in range(n):
        node.tick()


def test_reader_odometry_and_truth(context):
    """Odometry and ground truth of any shape between ticks: reads stay within the plan."""
    node = build(ReaderNode, 'reader', context, read_period=10.0)
    reads = capture(node.reads_pub)
    plan = node.scanner.plan
    now = now_of(node)

    @FUZZ
    @given(st.lists(st.one_of(odometry(now), pose_stamped(now)), min_size=1, max_size=4),
           st.integers(1, 14))
    def run(msgs, ticks):
        for msg in msgs:
            if isinstance(msg, Odometry):
                before = node.health.counters['bad_odom']
                node.on_odom(msg)
                t = msg.twist.twist
                if not finite(t.linear.x, t.linear.y, t.angular.z):
                    assert node.health.counters['bad_odom'] == before + 1
            else:
                before = node.health.counters['bad_truth']
                node.on_truth(msg)
                p, q = msg.pose.position, msg.pose.orientation
                if not finite(p.x, p.y, q.x, q.y, q.z, q.w):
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
    node = build(ReaderNode, 'reader', context, read_period=10.0, pointing='pan',
                  scan_when_still=False, pan_timeout=0.01)
    reads = capture(node.reads_pub)
    pans = capture(node.antenna_pub)
    plan = node.scanner.plan

    @FUZZ
    @given(st.lists(st.one_of(floats64, st.sampled_from([float(a) for a in plan.angles])),
                    min_size=1, max_size=4), st.integers(1, 14))
    def run(states, ticks):
        node.on_truth(_truth())  # the simulated reader reads once it knows where it is
        for value in states:
            before = node.health.counters['bad_antenna_state']
            node.on_antenna(Float64(data=value))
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
    node = build(ReaderNode, 'reader', context, read_period=10.0, pointing='base',
                  pan_timeout=0.01, base_scan_pause=0.0)
    reads = capture(node.reads_pub)
    turns = capture(node.cmd_pub)
    plan = node.scanner.plan
    now = now_of(node)

    @FUZZ
    @given(st.lists(st.one_of(odometry(now), motion_commands(now)), min_size=1, max_size=4),
           st.integers(1, 14))
    def run(msgs, ticks):
        node.on_truth(_truth())
        for msg in msgs:
            if isinstance(msg, Odometry):
                node.on_odom(msg)
            else:
                before = node.health.counters['bad_commands']
                early = node.health.counters['future_commands']
                node.on_command(msg)
                bad = not (math.isfinite(msg.duration) and 0.0 < msg.duration <= MAX_WINDOW)
                if msg.mode == MotionCommand.MOVE and bad:
                    assert node.health.counters['bad_commands'] == before + 1
                # Well ahead of the clock (1 s more than the tolerance: the clock runs on).
                ahead = convert.seconds(msg.header.stamp) - now_of(node) > STAMP_LEAD + 1.0
                if msg.mode == MotionCommand.MOVE and not bad and ahead:
                    assert node.health.counters['future_commands'] == early + 1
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
