"""wmr_sim_node: every subscription callback fed generated messages (see fuzzing.py)."""

from __future__ import annotations

import math

from fuzzing import (
    build,
    capture,
    check_odometry,
    finite,
    FUZZ,
    motion_commands,
)
from hypothesis import given
from hypothesis import strategies as st

from rfid_interfaces.msg import MotionCommand
from wmr_sim.wmr_sim_node import WmrSimNode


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
    return (not finite(msg.heading, msg.distance) or msg.distance < 0.0
            or abs(msg.heading) > math.pi + 1e-9)


def test_wmr_sim_commands(context):
    """Commands of any shape: the base counts each one it refuses, executes the rest and its
    odometry stays finite."""
    node = build(WmrSimNode, 'sim', context, rate_hz=1000.0)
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
            assert finite(p.x, p.y, q.z, q.w)
        del odoms[:], truths[:]
    try:
        run()
        assert node.health.counters['move_commands'] > 0
    finally:
        node.destroy_node()
