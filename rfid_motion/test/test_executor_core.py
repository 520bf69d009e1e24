"""ExecutorCore: which commands it executes, how it drives a base, when it stops (ROS-free).

The base here is the simulator's differential-drive model (an ideal base, or one whose
commands take effect a tick late, as over DDS), stepped in lockstep with the core's ticks.
"""

from __future__ import annotations

import math

import pytest

from rfid_core.kinematics import Pose2D
from rfid_motion.executor_core import (
    ABORTED,
    ALERT,
    Command,
    COMMANDER_LOST,
    DONE,
    DURATION,
    ERROR,
    ExecutorConfig,
    ExecutorCore,
    MOVE,
    ODOM_STALE,
    OK,
    PROBLEM,
    profile,
    REFUSED,
    REPLACED,
    Result,
    SHUTDOWN,
    STOP,
    STOPPED,
    Velocity,
    WARN,
)
from wmr_sim.diff_drive import DiffDriveBase

DT = 0.05
PLANNER = b'planner'
READER = b'reader'
OTHER = b'second planner'


class Loop:
    """A core and a base in lockstep; ``lag`` ticks between a command and its effect."""

    def __init__(self, lag: int = 0, start: float = 10.0, **config) -> None:
        self.core = ExecutorCore(ExecutorConfig(**config))
        self.base = DiffDriveBase()
        self.now = start
        self.lag = lag
        self.pending: list[Velocity] = []
        self.sent: list[Velocity] = []
        self.results: list[Result] = []
        self.odom = True
        self.core.odom(self.base.odom_pose, self.now)

    def take(self, actions) -> list:
        for a in actions:
            if isinstance(a, Velocity):
                self.sent.append(a)
                self.pending.append(a)
            elif isinstance(a, Result):
                self.results.append(a)
        while len(self.pending) > self.lag:
            v = self.pending.pop(0)
            self.base.cmd_vel(v.linear, v.angular, self.now)
        return actions

    def command(self, cmd: Command) -> list:
        return self.take(self.core.command(cmd, self.now))

    def run(self, seconds: float, every: int = 1) -> None:
        """Step the base ``seconds``; the core ticks every ``every`` steps (late ticks)."""
        for step in range(int(round(seconds / DT))):
            if step % every == 0:
                self.take(self.core.tick(self.now))
            self.now += DT
            self.base.step(self.now, DT)
            if self.odom:
                self.core.odom(self.base.odom_pose, self.now, None, self.base.linear_velocity,
                               self.base.angular_velocity)

    def travelled(self) -> float:
        p = self.base.true_pose
        return math.hypot(p.x, p.y)


def move(stamp: float, heading: float = 0.0, distance: float = 1.0, duration: float = 10.0,
         writer: bytes = PLANNER, scan_id: int = 0) -> Command:
    return Command(MOVE, stamp, heading, distance, duration, writer, scan_id)


def refused(actions) -> list[str]:
    return [a.message for a in actions
            if getattr(a, 'kind', None) == PROBLEM and a.counter == 'rejected_commands']


# --- the motion ------------------------------------------------------------------------------

@pytest.mark.parametrize('heading, distance', [(1.0, 1.0), (-math.pi, 0.5), (0.3, 0.0),
                                               (0.0, 0.004), (math.pi, 2.0), (-0.002, 0.3)])
def test_an_ideal_base_ends_exactly_on_the_commanded_turn_and_distance(heading, distance):
    loop = Loop()
    loop.command(move(loop.now, heading, distance, duration=15.0, scan_id=7))
    loop.run(15.0)
    done, = loop.results
    assert (done.status, done.scan_id) == (DONE, 7)
    assert done.turned == pytest.approx(heading, abs=1e-9)
    assert done.driven == pytest.approx(distance, abs=1e-9)
    p = loop.base.odom_pose
    assert (p.x, p.y) == pytest.approx((distance * math.cos(heading),
                                        distance * math.sin(heading)), abs=1e-9)
    assert not loop.base.moving and not loop.core.busy


def test_speeds_and_accelerations_stay_within_the_limits():
    loop = Loop(max_linear_speed=0.2, max_angular_speed=0.8, linear_accel=0.4,
                angular_accel=1.5)
    loop.command(move(loop.now, 2.5, 1.5, duration=15.0))
    loop.run(15.0)
    assert loop.results[0].status == DONE
    v = [s.linear for s in loop.sent]
    w = [s.angular for s in loop.sent]
    assert max(v) == pytest.approx(0.2) and min(v) >= 0.0
    assert max(map(abs, w)) == pytest.approx(0.8)
    # Up by at most accel * dt a tick; down as the braking profile wants, never abruptly
    # from speed (the last tick covers only what is left).
    assert max(b - a for a, b in zip(v[:-1], v[1:], strict=True)) <= 0.4 * DT + 1e-9
    assert max(abs(b) - abs(a) for a, b in zip(w[:-1], w[1:], strict=True)) <= 1.5 * DT + 1e-9
    assert max(a - b for a, b in zip(v[:-1], v[1:], strict=True)) <= 2 * 0.4 * DT + 1e-9


def test_the_turn_comes_first_and_the_drive_holds_the_heading():
    loop = Loop()
    loop.command(move(loop.now, -1.2, 0.8))
    loop.run(10.0)
    first_drive = next(i for i, s in enumerate(loop.sent) if s.linear > 0.0)
    assert all(s.linear == 0.0 for s in loop.sent[:first_drive])
    assert all(abs(s.angular) < 1e-9 for s in loop.sent[first_drive:])
    assert loop.base.odom_pose.yaw == pytest.approx(-1.2, abs=1e-9)


@pytest.mark.parametrize('lag', [1, 2])
def test_a_lagging_base_finishes_within_tolerance_without_backing_up(lag):
    loop = Loop(lag=lag)
    loop.command(move(loop.now, 0.7, 1.2))
    loop.run(10.0)
    done = loop.results[0]
    assert done.status == DONE
    c = loop.core.config
    p = loop.base.odom_pose
    assert abs(p.yaw - 0.7) <= c.heading_tolerance + 1e-9
    # What the base still did after the result (commands in flight) is within tolerance too.
    along = p.x * math.cos(0.7) + p.y * math.sin(0.7)
    assert abs(along - 1.2) <= c.distance_tolerance + 0.01
    assert all(s.linear >= 0.0 for s in loop.sent)


@pytest.mark.parametrize('every', [4, 8])
def test_late_ticks_ramp_per_second_not_per_tick_and_still_end_on_the_mark(every):
    # Ticks every 0.2 / 0.4 s instead of 0.05 s (a loaded computer, a simulated clock that
    # runs ahead): the window takes about as long as on time, not four or eight times longer.
    on_time = Loop()
    on_time.command(move(on_time.now, 1.0, 1.0))
    on_time.run(10.0)
    late = Loop()
    late.command(move(late.now, 1.0, 1.0))
    late.run(10.0, every=every)
    done, = late.results
    assert done.status == DONE
    assert done.elapsed <= on_time.results[0].elapsed + 4 * every * DT
    c = late.core.config
    p = late.base.odom_pose
    assert abs(p.yaw - 1.0) <= c.heading_tolerance + 1e-9
    along = p.x * math.cos(1.0) + p.y * math.sin(1.0)
    assert abs(along - 1.0) <= c.distance_tolerance + 1e-9
    assert all(s.linear >= 0.0 for s in late.sent)
    assert max(s.linear for s in late.sent) <= c.max_linear_speed + 1e-12


def test_a_window_longer_than_its_duration_is_cut_at_the_end_with_zero_velocity():
    loop = Loop()
    loop.command(move(loop.now, 0.0, 5.0, duration=4.0))
    loop.run(4.0)
    assert not loop.results
    loop.run(1.0)
    cut, = loop.results
    assert (cut.status, cut.reason) == (ABORTED, DURATION)
    assert 0.5 < cut.driven < 1.0 and cut.elapsed == pytest.approx(4.0)
    assert loop.sent[-1] == Velocity(0.0, 0.0)
    assert not loop.base.moving


def test_profile_never_passes_the_mark_in_one_tick():
    for left in (1e-4, 0.003, 0.02, 0.5, -0.3):
        for previous in (0.0, 0.1, 0.25, -0.25):
            v = profile(left, previous, 0.25, 0.5, DT)
            assert abs(v) * DT <= abs(left) + 1e-12 and v * left >= 0.0
    assert profile(0.0, 0.2, 0.25, 0.5, DT) == 0.0


# --- stops -------------------------------------------------------------------------------------

def test_a_stop_sends_zero_at_once_and_reports_what_was_done():
    loop = Loop()
    loop.command(move(loop.now, 0.0, 1.0))
    loop.run(2.0)
    actions = loop.command(Command(STOP, -(2.0**31)))
    assert actions[0] == Velocity(0.0, 0.0)
    stopped, = loop.results
    assert (stopped.status, stopped.reason) == (ABORTED, STOPPED)
    assert 0.0 < stopped.driven < 1.0
    loop.run(3.0)
    assert loop.travelled() < 0.5 and not loop.base.moving
    # And zeros for a few ticks after: a lost message cannot leave the base moving.
    assert loop.sent[-3:] == [Velocity(0.0, 0.0)] * 3


def test_a_new_move_replaces_the_window_in_progress():
    loop = Loop()
    loop.command(move(loop.now, 0.0, 2.0))
    loop.run(1.0)
    loop.command(move(loop.now, 0.5, 0.2))
    assert (loop.results[0].status, loop.results[0].reason) == (ABORTED, REPLACED)


def test_stale_odometry_aborts_the_window_with_zero_and_refuses_moves():
    loop = Loop(odom_timeout=0.5)
    loop.command(move(loop.now, 0.0, 2.0))
    loop.run(1.0)
    loop.odom = False
    loop.run(1.0)
    stale, = loop.results
    assert (stale.status, stale.reason) == (ABORTED, ODOM_STALE)
    assert loop.sent[-4] == Velocity(0.0, 0.0) or Velocity(0.0, 0.0) in loop.sent[-4:]
    assert refused(loop.command(move(loop.now)))
    assert loop.core.status(loop.now)[0] == WARN
    assert loop.results[-1].status == REFUSED


def test_shutdown_stands_still_and_refuses_what_comes_after():
    loop = Loop()
    loop.command(move(loop.now, 0.0, 1.0))
    loop.run(1.0)
    assert loop.take(loop.core.shutdown(loop.now))[0] == Velocity(0.0, 0.0)
    assert loop.results[-1].reason == SHUTDOWN
    assert refused(loop.command(move(loop.now)))


def test_odometry_with_nan_is_ignored_and_counted():
    c = ExecutorCore()
    notes = c.odom(Pose2D(math.nan, 0.0, 0.0), 1.0)
    assert notes[0].counter == 'bad_odometry' and c.pose is None
    assert c.odom(None, 1.0)[0].kind == PROBLEM


# --- which commands are executed (the base's contract, unchanged) ------------------------------

@pytest.mark.parametrize('stamp', [10.0 + 1e6, float(2**31 - 1), 10.0 + 0.6])
def test_a_move_stamped_in_the_future_is_refused_and_counted(stamp):
    loop = Loop(max_future=0.5)
    reasons = refused(loop.command(move(stamp)))
    assert reasons and 'in the future' in reasons[0]
    loop.run(5.0)
    assert loop.travelled() == 0.0 and loop.core.rejected == 1
    assert loop.results[0].status == REFUSED
    assert loop.core.status(loop.now)[0] == WARN


def test_a_move_stamped_a_little_ahead_runs_from_now():
    loop = Loop(max_future=0.5)
    assert not refused(loop.command(move(10.4, distance=2.0, duration=4.0)))
    assert loop.core.window.end == pytest.approx(14.0)


@pytest.mark.parametrize('stamp', [10.0 - 1.01, -(2.0**31), 0.0, -5.0])
def test_a_stale_move_is_refused(stamp):
    loop = Loop(max_command_age=1.0)
    reasons = refused(loop.command(move(stamp)))
    assert reasons and 'stale' in reasons[0]
    assert not loop.core.busy


def test_a_late_move_runs_in_its_own_window_and_ends_when_its_commander_expects():
    loop = Loop(max_command_age=20.0)
    assert not refused(loop.command(move(7.0, distance=0.5, duration=10.0)))
    assert loop.core.window.end == pytest.approx(17.0)
    loop.run(10.0)
    assert loop.travelled() == pytest.approx(0.5)


def test_a_move_whose_window_is_over_is_refused_whatever_the_age_limit():
    loop = Loop(max_command_age=60.0, start=20.0)
    reasons = refused(loop.command(move(10.0, duration=10.0)))
    assert reasons and 'window ended' in reasons[0]


def test_a_move_longer_than_max_window_is_refused():
    """The hung commander of the probe: one 40 s, 10 m MOVE must not drive for 40 s."""
    loop = Loop(max_window=15.0)
    reasons = refused(loop.command(move(loop.now, distance=10.0, duration=40.0)))
    assert reasons and 'max_window' in reasons[0]
    loop.run(20.0)
    assert loop.travelled() == 0.0
    assert not refused(loop.command(move(loop.now, distance=10.0, duration=15.0)))
    loop.run(20.0)
    # Cut at 15 s: never more than 15 s at top speed; the half-second ramp costs a little.
    assert 0.25 * 15.0 - 0.25 * 0.5 < loop.travelled() < 0.25 * 15.0


@pytest.mark.parametrize('bad', [
    dict(heading=math.nan), dict(heading=4.0), dict(distance=-0.1), dict(distance=math.inf),
    dict(duration=0.0), dict(duration=-1.0), dict(duration=math.nan)])
def test_a_bad_move_is_refused_and_does_not_cancel_the_window_in_progress(bad):
    loop = Loop()
    loop.command(move(loop.now, distance=1.0))
    loop.run(1.0)
    assert refused(loop.command(move(loop.now, **bad)))
    loop.run(10.0)
    assert loop.travelled() == pytest.approx(1.0)
    assert [r.status for r in loop.results] == [REFUSED, DONE]


def test_an_unknown_mode_is_refused_and_a_stop_is_always_obeyed():
    loop = Loop()
    assert refused(loop.command(Command('mode 7', 10.0, 0.0, 1.0, 10.0)))
    loop.command(move(loop.now, distance=1.0))
    loop.run(1.0)
    loop.command(Command(STOP, math.nan))
    loop.run(5.0)
    assert loop.travelled() < 0.3


# --- liveliness and commanders -----------------------------------------------------------------

def test_the_last_writer_lost_pauses_the_window_and_a_writer_back_lets_it_finish():
    loop = Loop()
    c = loop.core
    c.liveliness(1, 1)
    loop.command(move(loop.now, distance=1.0, duration=10.0))
    loop.run(1.5)
    actions = loop.take(c.liveliness(0, -1))
    assert Velocity(0.0, 0.0) in actions
    assert [a.counter for a in actions if getattr(a, 'kind', '') == PROBLEM] == [
        'commanders_lost']
    assert not c.moving and c.status(loop.now) == (WARN, 'stopped: no live writer of cmd_motion')
    loop.run(1.0)
    paused_at = loop.travelled()
    loop.run(1.0)
    assert loop.travelled() == paused_at
    c.liveliness(1, 1)
    assert c.moving and c.status(loop.now)[0] == OK
    loop.run(7.0)
    assert loop.travelled() == pytest.approx(1.0)


def test_a_window_that_ended_while_no_writer_was_alive_is_not_resumed():
    loop = Loop()
    c = loop.core
    c.liveliness(1, 1)
    loop.command(move(loop.now, distance=2.0, duration=4.0))
    loop.run(1.0)
    loop.take(c.liveliness(0, -1))
    loop.run(5.0)
    assert loop.results[-1].reason == COMMANDER_LOST
    stopped_at = loop.travelled()
    c.liveliness(1, 1)
    loop.run(5.0)
    assert not c.busy and loop.travelled() == stopped_at


def test_two_planners_driving_are_an_error_the_readers_turns_are_not():
    loop = Loop(conflict_window=30.0)
    c = loop.core
    c.liveliness(2, 2)
    loop.command(move(10.0, writer=PLANNER))
    loop.run(2.0)
    # The reader in `pointing: base`: heading-only turns on the same topic.
    loop.command(move(loop.now, heading=0.5, distance=0.0, writer=READER))
    loop.command(Command(STOP, loop.now, writer=OTHER))
    assert not c.conflict and c.status(loop.now)[0] != ERROR
    actions = loop.command(move(loop.now, writer=OTHER))
    assert [a.counter for a in actions if getattr(a, 'kind', '') == ALERT] == ['conflicts']
    assert c.conflict and c.commanders == 2 and c.status(loop.now)[0] == ERROR
    assert not [a for a in loop.command(move(loop.now, writer=PLANNER))
                if getattr(a, 'kind', '') == ALERT]
    loop.run(29.0)
    assert c.conflict
    loop.command(move(loop.now, writer=PLANNER))
    loop.run(1.5)
    assert not c.conflict and c.commanders == 1


def test_a_writer_lost_forgets_the_commanders_so_a_restarted_planner_is_no_conflict():
    loop = Loop()
    c = loop.core
    c.liveliness(1, 1)
    loop.command(move(loop.now, writer=PLANNER))
    c.liveliness(0, -1)
    c.liveliness(1, 1)
    loop.command(move(loop.now, writer=OTHER))
    assert not c.conflict and c.commanders == 1


def test_writer_tracks_tell_interleaved_writers_apart_by_their_sequence_numbers():
    c = ExecutorCore()
    planner = [c.writer_of(n, MOVE, 0.5, 10.0 + n) for n in (1, 2)]
    reader = [c.writer_of(n, MOVE, 0.0, 13.0 + n) for n in (1, 2, 3)]
    planner += [c.writer_of(n, MOVE, 0.5, 20.0 + n) for n in (3, 5)]
    reader.append(c.writer_of(4, MOVE, 0.0, 30.0))
    assert len(set(planner)) == 1 and len(set(reader)) == 1 and planner[0] != reader[0]
    assert c.writer_of(None, MOVE, 0.5, 31.0) == b''


@pytest.mark.parametrize('bad', [
    dict(max_window=0.0), dict(max_command_age=-1.0), dict(max_future=math.nan),
    dict(conflict_window=0.0), dict(max_window=math.inf), dict(linear_accel=0.0),
    dict(max_angular_speed=-1.0), dict(heading_tolerance=math.inf), dict(rate_hz=0.0),
    dict(odom_timeout=0.01), dict(idle_zero_ticks=-1)])
def test_the_config_refuses_values_that_would_break_the_executor(bad):
    with pytest.raises(ValueError):
        ExecutorConfig(**bad)
