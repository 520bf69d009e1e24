"""planner_node: every subscription callback fed generated messages (see fuzzing.py)."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fuzzing import (
    build,
    capture,
    check_command,
    estimates,
    finite,
    FUZZ,
    now_of,
    text,
    uint8,
)
from hypothesis import given
from hypothesis import strategies as st
import pytest

from rfid_interfaces.msg import MotionCommand, TargetEstimate
from rfid_mpc_planner.planner_node import PlannerNode


def _bad_estimate(msg: TargetEstimate) -> bool:
    if not msg.found:
        return False
    if not finite(msg.range, msg.bearing, msg.range_stddev, msg.bearing_stddev):
        return True
    return (msg.range < 0.0 or msg.range_stddev < 0.0 or msg.bearing_stddev < 0.0
            or abs(msg.bearing) > math.pi + 1e-6)


@pytest.mark.parametrize('mode', ['paper', 'free', 'robust'])
def test_planner_estimates(context, mode):
    """Any estimate: refused ones are counted and command nothing, the rest command safe
    windows."""
    node = build(PlannerNode, 'plan', context, mode=mode)
    sent = capture(node._pub)
    paths = capture(node._plan_pub)
    now = now_of(node)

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
                assert finite(p.x, p.y, q.z, q.w)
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
    node = build(PlannerNode, 'plan', context)
    if not hasattr(node, '_on_diagnostics'):
        node.destroy_node()
        pytest.skip('this planner_node watches no /diagnostics')
    sent = capture(node._pub)
    now = now_of(node)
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
