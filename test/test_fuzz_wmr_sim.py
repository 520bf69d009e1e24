"""wmr_sim: the base's core fed generated events (see fuzzing.py): commands of any shape and
stamp (int32 seconds, far past and future), several writers, liveliness changes, ticks."""

from __future__ import annotations

import math

from fuzzing import FUZZ, motion_commands
from hypothesis import given
from hypothesis import strategies as st

from rfid_interfaces.msg import MotionCommand
from wmr_sim import base_core
from wmr_sim.base_core import BaseConfig, BaseCore
from wmr_sim.robot import SimRobot
from wmr_sim.wmr_sim_node import command_from_msg

DT = 0.05
START = 100.0


def _refused(msg: MotionCommand, now: float, c: BaseConfig) -> bool:
    """The contract, stated independently of the core."""
    if msg.mode == MotionCommand.STOP:
        return False
    if msg.mode != MotionCommand.MOVE:
        return True
    stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    if now - stamp > c.max_command_age or stamp - now > c.max_future:
        return True
    if not (math.isfinite(msg.duration) and 0.0 < msg.duration <= c.max_window):
        return True
    if stamp + msg.duration <= now:
        return True
    return (not (math.isfinite(msg.heading) and math.isfinite(msg.distance))
            or msg.distance < 0.0 or abs(msg.heading) > math.pi + 1e-9)


events = st.one_of(
    st.tuples(st.just('command'), motion_commands(START), st.booleans(), st.integers(0, 2)),
    st.tuples(st.just('alive'), st.integers(0, 3)),
    st.tuples(st.just('tick'), st.integers(1, 40)),
)


@FUZZ
@given(st.lists(events, min_size=1, max_size=25))
def test_the_base_core_refuses_exactly_the_bad_commands_and_never_moves_unsafely(seq):
    config = BaseConfig()
    core = BaseCore(SimRobot(), config)
    now = START
    alive = 1
    core.liveliness(1, 1)
    numbers = [0, 0, 0]
    for event in seq:
        if event[0] == 'command':
            _, msg, fresh, writer = event
            if fresh:
                msg.header.stamp.sec, msg.header.stamp.nanosec = int(now), \
                    int(round((now - int(now)) * 1e9)) % 10**9
            numbers[writer] += 1
            cmd = command_from_msg(msg)
            who = core.writer_of(numbers[writer], cmd.kind, cmd.distance, now)
            before = core.rejected
            window = core.robot.window
            notes = core.command(cmd.__class__(cmd.kind, cmd.stamp, cmd.heading, cmd.distance,
                                               cmd.duration, who), now)
            refused = _refused(msg, now, config)
            assert core.rejected == before + int(refused)
            if refused:
                # A refused command never replaces nor cancels the window in progress.
                assert core.robot.window is window
                assert [n.counter for n in notes] == ['rejected_commands']
            elif msg.mode == MotionCommand.STOP:
                assert not core.robot.moving
            else:
                w = core.robot.window
                assert w is not None and w.end - w.start <= config.max_window + 1e-9
                assert w.end <= now + config.max_window + 1e-9
        elif event[0] == 'alive':
            change = event[1] - alive
            alive = event[1]
            core.liveliness(alive, change)
            if alive == 0 and change < 0:
                assert not core.robot.moving
        else:
            for _ in range(event[1]):
                before = core.robot.true_pose
                now += DT
                core.tick(now, DT)
                p = core.robot.true_pose
                assert all(math.isfinite(v) for v in (p.x, p.y, p.yaw))
                if core.commander_lost:
                    assert (p.x, p.y, p.yaw) == (before.x, before.y, before.yaw)
        level, _ = core.status()
        assert level in (base_core.OK, base_core.WARN, base_core.ERROR)
        assert (level == base_core.ERROR) == core.conflict
        assert core.conflict == (core.commanders > 1)
