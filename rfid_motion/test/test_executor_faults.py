"""ExecutorCore against a faulty base and faulty odometry, and its outside stops (ROS-free):
a writer whose liveliness lapses while another is alive, odometry that jumps or is stamped
long ago, a base that does not follow (stuck, inverted), a twist of 1e6, the safety input,
and no base on cmd_vel. Each window ends at once or within ``follow_timeout``, at ERROR.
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
    ERROR,
    ExecutorConfig,
    ExecutorCore,
    MOVE,
    NO_BASE,
    NOT_FOLLOWING,
    ODOM_JUMP,
    on_simulated_clock,
    PROBLEM,
    REFUSED,
    Result,
    SAFETY,
    Velocity,
    WARN,
)
from wmr_sim.diff_drive import DiffDriveBase

DT = 0.05


class FaultyLoop:
    """A core and a base in lockstep, with the base's commands and odometry mapped through
    faults: ``linear_sign`` / ``angular_sign`` (-1: inverted, 0: stuck), ``offset`` added to
    every odometry pose from now on, ``twist`` replacing the reported speeds, ``stamp_age``
    (s) subtracted from the stamps."""

    def __init__(self, **config) -> None:
        self.core = ExecutorCore(ExecutorConfig(**config))
        self.base = DiffDriveBase()
        self.now = 10.0
        self.linear_sign = 1.0
        self.angular_sign = 1.0
        self.offset = Pose2D()
        self.twist: tuple[float, float] | None = None
        self.stamp_age = 0.0
        self.sent: list[Velocity] = []
        self.results: list[Result] = []
        self.notes: list = []
        self.feed()

    def take(self, actions) -> list:
        for a in actions:
            if isinstance(a, Velocity):
                self.sent.append(a)
                self.base.cmd_vel(self.linear_sign * a.linear, self.angular_sign * a.angular,
                                  self.now)
            elif isinstance(a, Result):
                self.results.append(a)
            else:
                self.notes.append(a)
        return actions

    def feed(self) -> list:
        p = self.base.odom_pose
        pose = Pose2D(p.x + self.offset.x, p.y + self.offset.y, p.yaw + self.offset.yaw)
        linear, angular = self.twist or (self.base.linear_velocity, self.base.angular_velocity)
        return self.take(self.core.odom(pose, self.now, self.now - self.stamp_age, linear,
                                        angular))

    def command(self, heading: float = 0.0, distance: float = 1.0,
                duration: float = 10.0) -> list:
        return self.take(self.core.command(
            Command(MOVE, self.now, heading, distance, duration, b'planner'), self.now))

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds / DT))):
            self.take(self.core.tick(self.now))
            self.now += DT
            self.base.step(self.now, DT)
            self.feed()

    def run_until_result(self, seconds: float) -> float:
        """Run until a window ends (at most ``seconds``); the time it took."""
        start = self.now
        while not self.results and self.now - start < seconds:
            self.run(DT)
        return self.now - start

    def counted(self, kind: str) -> list[str]:
        return [n.counter for n in self.notes if n.kind == kind]


# --- a commander's liveliness counts for its own window ----------------------------------------

def test_a_lapsed_writer_pauses_the_window_while_another_writer_is_alive():
    # The planner (killed or hung) lapses while the reader, which also writes cmd_motion,
    # stays alive: the robot stops, and the window ends as its commander's loss.
    loop = FaultyLoop()
    c = loop.core
    c.liveliness(2, 2)
    loop.command(distance=2.0, duration=10.0)
    loop.run(1.5)
    actions = loop.take(c.liveliness(1, -1, 1, 1))
    assert Velocity(0.0, 0.0) in actions and not c.moving
    assert c.status(loop.now)[0] == WARN
    stopped_at = loop.base.true_pose.x
    loop.run(9.0)
    result, = loop.results
    assert (result.status, result.reason) == (ABORTED, COMMANDER_LOST)
    assert loop.base.true_pose.x == pytest.approx(stopped_at, abs=0.02)
    assert stopped_at < 0.5


def test_a_hung_writer_back_before_the_end_lets_the_window_go_on():
    loop = FaultyLoop()
    c = loop.core
    c.liveliness(2, 2)
    loop.command(distance=1.0, duration=10.0)
    loop.run(1.0)
    loop.take(c.liveliness(1, -1, 1, 1))
    loop.run(1.0)
    assert not c.moving
    # SIGCONT: alive again; a writer that is only removed (a killed one) resumes nothing.
    loop.take(c.liveliness(1, 0, 1, 0))
    assert not c.moving
    loop.take(c.liveliness(2, 1, 0, -1))
    assert c.moving
    loop.run(7.0)
    assert loop.results[0].status == DONE


def test_a_writer_that_goes_cleanly_does_not_pause_the_window():
    loop = FaultyLoop()
    c = loop.core
    c.liveliness(2, 2)
    loop.command(distance=1.0, duration=10.0)
    loop.run(1.0)
    loop.take(c.liveliness(1, -1, 0, 0))
    assert c.moving
    loop.run(8.0)
    assert loop.results[0].status == DONE


# --- odometry ----------------------------------------------------------------------------------

@pytest.mark.parametrize('offset', [Pose2D(-1.0, 0.0, 0.0), Pose2D(1.0, 0.0, 0.0),
                                    Pose2D(0.0, 0.0, 0.5)],
                         ids=['reset 1 m back', '1 m forward', '+0.5 rad'])
def test_an_odometry_jump_aborts_the_window_at_error(offset):
    loop = FaultyLoop()
    loop.command(distance=1.0, duration=10.0)
    loop.run(1.5)
    assert not loop.results
    loop.offset = offset
    actions = loop.feed()
    assert Velocity(0.0, 0.0) in actions
    result, = loop.results
    assert (result.status, result.reason) == (ABORTED, ODOM_JUMP)
    assert 'odom_jumps' in loop.counted(ALERT)
    level, message = loop.core.status(loop.now)
    assert level == ERROR and 'jumped' in message
    loop.run(3.0)
    assert not loop.base.moving and loop.base.true_pose.x < 0.5


def test_odometry_within_the_limits_is_no_jump():
    loop = FaultyLoop(max_linear_speed=0.5)
    loop.command(distance=2.0, duration=10.0)
    loop.run(10.0)
    assert loop.results[0].status == DONE and not loop.counted(ALERT)


@pytest.mark.parametrize('age', [100.0, 10.0])
def test_odometry_stamped_long_ago_is_stale_and_warned(age):
    loop = FaultyLoop()
    loop.stamp_age = age
    loop.feed()
    assert not loop.core.odom_fresh(loop.now)
    assert 'stale_odometry_stamps' in loop.counted(PROBLEM)
    actions = loop.command()
    assert any(isinstance(a, Result) and a.status == REFUSED for a in actions)


def test_odometry_stamped_zero_is_stale_but_not_before_a_simulated_clock_starts():
    core = ExecutorCore()
    notes = core.odom(Pose2D(), 0.0, 0.0)
    assert not [n for n in notes if n.counter == 'stale_odometry_stamps']
    notes = core.odom(Pose2D(), 50.0, 0.0)
    assert [n.counter for n in notes] == ['stale_odometry_stamps']
    assert not core.odom_fresh(50.0)


def test_a_bogus_twist_does_not_spin_the_robot():
    loop = FaultyLoop()
    loop.twist = (0.0, 1e6)
    loop.command(distance=1.0, duration=10.0)
    loop.run(10.0)
    assert loop.results[0].status == DONE
    assert max(abs(v.angular) for v in loop.sent) < 0.05
    assert abs(loop.base.true_pose.yaw) < 0.02
    assert loop.base.true_pose.x == pytest.approx(1.0, abs=0.01)
    assert 'bad_odometry_twist' in loop.counted(PROBLEM)


# --- a base that does not follow ---------------------------------------------------------------

@pytest.mark.parametrize('heading, distance, linear_sign, angular_sign', [
    (0.0, 1.0, -1.0, 1.0), (1.0, 0.0, 1.0, -1.0), (0.0, 1.0, 0.0, 0.0), (1.0, 0.0, 1.0, 0.0)],
    ids=['drive inverted', 'turn inverted', 'stuck drive', 'stuck turn'])
def test_a_base_that_does_not_follow_ends_the_window_at_error_within_two_seconds(
        heading, distance, linear_sign, angular_sign):
    loop = FaultyLoop()
    loop.linear_sign, loop.angular_sign = linear_sign, angular_sign
    loop.command(heading=heading, distance=distance, duration=10.0)
    took = loop.run_until_result(10.0)
    result, = loop.results
    assert (result.status, result.reason) == (ABORTED, NOT_FOLLOWING)
    assert took <= 2.0
    assert loop.sent[-1] == Velocity(0.0, 0.0)
    level, message = loop.core.status(loop.now)
    assert level == ERROR and 'does not follow' in message
    p = loop.base.true_pose
    assert math.hypot(p.x, p.y) < 0.3 and abs(p.yaw) < 1.0


def test_a_lagging_base_is_followed_to_the_end():
    # Commands that take effect 0.3 s late: most of what is asked is made, no fault.
    loop = FaultyLoop()
    _lagging(loop, 6)
    loop.command(heading=0.0, distance=1.0, duration=15.0)
    loop.run(16.0)
    assert loop.results and loop.results[0].reason != NOT_FOLLOWING
    assert loop.base.true_pose.x > 0.9


def _lagging(loop: FaultyLoop, ticks: int) -> None:
    """The base gets each command ``ticks`` ticks late."""
    pending: list[Velocity] = []
    base_cmd = loop.base.cmd_vel

    def late(linear: float, angular: float, now: float) -> None:
        pending.append(Velocity(linear, angular))
        if len(pending) > ticks:
            v = pending.pop(0)
            base_cmd(v.linear, v.angular, now)
    loop.base.cmd_vel = late


def test_on_a_simulated_clock_the_allowance_for_a_wall_clock_delay_grows_with_its_factor():
    # 0.2 s of wall clock between a command and the base (a loaded machine) is 1 s on a
    # simulated clock five times as fast: a base that follows, seen through that delay.
    delay = round(1.0 / DT)
    fast = FaultyLoop(**on_simulated_clock(5.0))
    _lagging(fast, delay)
    fast.command(heading=0.0, distance=1.0, duration=15.0)
    fast.run(16.0)
    assert fast.results[0].status == DONE and fast.base.true_pose.x > 0.99
    # With the wall clock's allowances the same delay looks like a stuck base.
    plain = FaultyLoop()
    _lagging(plain, delay)
    plain.command(heading=0.0, distance=1.0, duration=15.0)
    plain.run(16.0)
    assert plain.results[0].reason == NOT_FOLLOWING
    assert on_simulated_clock(1.0)['follow_timeout'] == ExecutorConfig().follow_timeout
    # A factor the simulator refuses changes nothing here.
    assert all(on_simulated_clock(bad) == {} for bad in (0.0, -1.0, math.nan, math.inf, 'x'))


# --- outside stops -----------------------------------------------------------------------------

def test_the_safety_input_stops_at_once_holds_and_releases():
    loop = FaultyLoop()
    c = loop.core
    loop.command(distance=1.0, duration=10.0)
    loop.run(1.0)
    actions = loop.take(c.safety(True, 'bumper', loop.now))
    assert actions[0] == Velocity(0.0, 0.0)
    result, = loop.results
    assert (result.status, result.reason) == (ABORTED, SAFETY)
    assert c.status(loop.now) == (WARN, 'safety stop: bumper')
    assert any(isinstance(a, Result) and a.status == REFUSED for a in loop.command())
    loop.run(1.0)
    assert not loop.base.moving
    loop.take(c.safety(False, '', loop.now))
    loop.command(distance=0.5, duration=10.0)
    loop.run(8.0)
    assert loop.results[-1].status == DONE


def test_a_window_with_no_base_on_cmd_vel_sends_no_motion_and_ends_at_error():
    loop = FaultyLoop()
    c = loop.core
    c.base('no subscriber on cmd_vel')
    loop.command(distance=1.0, duration=10.0)
    took = loop.run_until_result(10.0)
    result, = loop.results
    assert (result.status, result.reason) == (ABORTED, NO_BASE)
    assert took <= 1.5 and all(v == Velocity(0.0, 0.0) for v in loop.sent)
    assert c.status(loop.now) == (ERROR, 'no subscriber on cmd_vel')


def test_a_base_that_appears_in_time_takes_the_window():
    loop = FaultyLoop()
    c = loop.core
    c.base('no subscriber on cmd_vel')
    loop.command(distance=0.5, duration=10.0)
    loop.run(0.5)
    c.base(None)
    loop.run(8.0)
    assert loop.results[0].status == DONE
