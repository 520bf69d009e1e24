"""motion_executor: the executor's core fed generated events (see fuzzing.py): MotionCommand
messages of any shape and stamp, from several writers, odometry (NaN included) or none,
liveliness changes and ticks, with a differential-drive base in the loop."""

from __future__ import annotations

import math

from fuzzing import FUZZ, motion_commands
from hypothesis import given
from hypothesis import strategies as st

from rfid_core.kinematics import Pose2D
from rfid_interfaces.msg import MotionCommand
from rfid_motion import executor_core
from rfid_motion.executor_core import Command, ExecutorConfig, ExecutorCore, Result, Velocity
from rfid_motion.motion_executor import command_from_msg
from wmr_sim.diff_drive import DiffDriveBase

DT = 0.05
START = 100.0
ZERO = Velocity(0.0, 0.0)


def _refused(msg: MotionCommand, now: float, c: ExecutorConfig, odom_fresh: bool) -> bool:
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
    if (not (math.isfinite(msg.heading) and math.isfinite(msg.distance))
            or msg.distance < 0.0 or abs(msg.heading) > math.pi + 1e-9):
        return True
    return not odom_fresh


events = st.one_of(
    st.tuples(st.just('command'), motion_commands(START), st.booleans(), st.integers(0, 2)),
    st.tuples(st.just('alive'), st.integers(0, 3)),
    st.tuples(st.just('tick'), st.integers(1, 40), st.booleans(), st.integers(0, 3)),
    st.tuples(st.just('bad odom'), st.sampled_from([math.nan, math.inf, -math.inf])),
)


@FUZZ
@given(st.lists(events, min_size=1, max_size=25))
def test_the_executor_refuses_exactly_the_bad_commands_and_never_drives_unsafely(seq):
    config = ExecutorConfig()
    core = ExecutorCore(config)
    base = DiffDriveBase()
    now = START
    alive = 1
    core.liveliness(1, 1)
    core.odom(base.odom_pose, now)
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
            window = core.window
            odom_fresh = core.odom_fresh(now)
            actions = core.command(Command(cmd.kind, cmd.stamp, cmd.heading, cmd.distance,
                                           cmd.duration, who, cmd.scan_id), now)
            refused = _refused(msg, now, config, odom_fresh)
            assert core.rejected == before + int(refused)
            results = [a for a in actions if isinstance(a, Result)]
            if refused:
                # A refused command never replaces nor cancels the window in progress.
                assert core.window is window
                assert [r.status for r in results] == [executor_core.REFUSED]
            elif msg.mode == MotionCommand.STOP:
                assert actions[0] == ZERO and core.window is None
            else:
                w = core.window
                assert w is not None and w.end - w.start <= config.max_window + 1e-9
                assert w.end <= now + config.max_window + 1e-9
            for a in actions:
                if isinstance(a, Velocity):
                    base.cmd_vel(a.linear, a.angular, now)
        elif event[0] == 'alive':
            change = event[1] - alive
            alive = event[1]
            actions = core.liveliness(alive, change)
            if alive == 0 and change < 0:
                assert ZERO in actions and not core.moving
        elif event[0] == 'bad odom':
            assert core.odom(Pose2D(event[1], 0.0, 0.0), now)[0].counter == 'bad_odometry'
        else:
            _, ticks, odom, lag = event
            for _ in range(ticks):
                busy = core.busy and core.moving
                actions = core.tick(now)
                for a in actions:
                    if not isinstance(a, Velocity):
                        continue
                    assert math.isfinite(a.linear) and math.isfinite(a.angular)
                    assert 0.0 <= a.linear <= config.max_linear_speed + 1e-9
                    assert abs(a.angular) <= config.max_angular_speed + 1e-9
                    if a != ZERO:
                        # Motion only for a window being executed, on fresh odometry.
                        assert busy and core.odom_fresh(now) and not core.commander_lost
                    base.cmd_vel(a.linear, a.angular, now)
                if any(isinstance(a, Result) for a in actions):
                    assert ZERO in actions
                now += DT
                base.step(now, DT)
                if odom:
                    core.odom(base.odom_pose, now, now - DT * lag, base.linear_velocity,
                              base.angular_velocity)
                p = base.true_pose
                assert all(math.isfinite(v) for v in (p.x, p.y, p.yaw))
        level, _ = core.status(now)
        assert level in (executor_core.OK, executor_core.WARN, executor_core.ERROR)
        assert (level == executor_core.ERROR) == core.conflict
        assert core.conflict == (core.commanders > 1)
