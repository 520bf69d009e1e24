"""motion_executor: the executor's core fed generated events (see fuzzing.py): MotionCommand
messages of any shape and stamp, from several writers, odometry (NaN included) or none,
liveliness changes (a writer lapsing while another lives) and ticks, with a
differential-drive base in the loop that may turn faulty (inverted signs, stuck) and
odometry that may jump, come stamped long ago or report a bogus twist."""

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
    # Faults of a base and its odometry, and valid drives for them to spoil.
    st.tuples(st.just('drive'), st.floats(-3.0, 3.0), st.floats(0.0, 2.0),
              st.floats(1.0, 10.0)),
    st.tuples(st.just('lapse')),
    st.tuples(st.just('base'), st.sampled_from(['ok', 'inverted linear', 'inverted angular',
                                                'stuck'])),
    st.tuples(st.just('jump'), st.sampled_from([(-1.0, 0.0), (1.0, 0.0), (0.0, 0.5),
                                                (0.0, -2.0)])),
    st.tuples(st.just('odom stamps'), st.sampled_from([0.0, 100.0, START])),
    st.tuples(st.just('twist'), st.sampled_from([None, 1e6, -1e6])),
)
# How long a window may go on commanding motion on a base that does not follow (s): the
# progress horizon, and the ramp until the commands ask for enough to judge.
FOLLOW_BOUND = ExecutorConfig().follow_timeout + 1.0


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
    signs = (1.0, 1.0)          # the base's faults: what it makes of each command
    offset = (0.0, 0.0)         # odometry jumps so far (x, yaw)
    stamp_age = None            # odometry stamped this long ago (None: by its lag)
    twist = None                # a bogus reported turn rate
    faulty = (None, 0)          # (window, ticks of motion commanded on a faulty base)

    def send(v: Velocity) -> None:
        base.cmd_vel(signs[0] * v.linear, signs[1] * v.angular, now)

    def feed(at: float, lag: int) -> list:
        p = base.odom_pose
        stamp = at - DT * lag if stamp_age is None else at - stamp_age
        return core.odom(Pose2D(p.x + offset[0], p.y, p.yaw + offset[1]), at, stamp,
                         base.linear_velocity, base.angular_velocity if twist is None
                         else twist)

    for event in seq:
        if event[0] == 'drive':
            _, heading, distance, duration = event
            for a in core.command(Command(executor_core.MOVE, now, heading, distance,
                                          duration, b'planner'), now):
                if isinstance(a, Velocity):
                    send(a)
        elif event[0] == 'command':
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
                    send(a)
        elif event[0] == 'lapse':
            # A writer's liveliness lapses (killed, hung) while another stays alive.
            window = core.window
            actions = core.liveliness(max(alive, 1), -1 if alive > 1 else 0, 1, 1)
            alive = max(alive - 1, 1)
            if window is not None:
                assert ZERO in actions and not core.moving
        elif event[0] == 'base':
            signs = {'ok': (1.0, 1.0), 'inverted linear': (-1.0, 1.0),
                     'inverted angular': (1.0, -1.0), 'stuck': (0.0, 0.0)}[event[1]]
        elif event[0] == 'jump':
            offset = (offset[0] + event[1][0], offset[1] + event[1][1])
            window = core.window
            actions = feed(now, 0)
            if window is not None:
                # Never followed: the window ends on the jump, with zero velocity.
                assert core.window is None and ZERO in actions
                assert any(isinstance(a, Result) and a.reason == executor_core.ODOM_JUMP
                           for a in actions)
        elif event[0] == 'odom stamps':
            stamp_age = None if event[1] == START else now - event[1]
        elif event[0] == 'twist':
            twist = event[1]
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
                        assert abs(a.angular) < 1e3  # a bogus twist never spins it
                        if signs != (1.0, 1.0):
                            # A base that does not follow is given up on in bounded time.
                            w, n = faulty
                            faulty = (core.window, n + 1 if w is core.window else 1)
                            assert faulty[1] * DT <= FOLLOW_BOUND
                    send(a)
                if any(isinstance(a, Result) for a in actions):
                    assert ZERO in actions
                now += DT
                base.step(now, DT)
                if odom:
                    feed(now, lag)
                p = base.true_pose
                assert all(math.isfinite(v) for v in (p.x, p.y, p.yaw))
        level, _ = core.status(now)
        assert level in (executor_core.OK, executor_core.WARN, executor_core.ERROR)
        assert level == executor_core.ERROR or not core.conflict
        assert core.conflict == (core.commanders > 1)
