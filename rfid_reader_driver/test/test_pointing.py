"""Pointing sequencing without ROS: the pan unit, turning the base itself, the scan rate."""

import math

import pytest

from rfid_reader_driver.pointing import BasePointer, PanPointer, PointStatus, ScanRate

Q = math.pi / 4.0


def test_pan_waits_for_a_fresh_state_then_stays_ready():
    pan = PanPointer(0.02, 1.0)
    assert pan.on_state(Q)  # before any command: remembered, but says nothing
    pan.command(Q, 0.0)
    assert pan.check(0.1) == PointStatus.WAIT
    assert not pan.on_state(math.nan)
    assert pan.on_state(Q + 0.01)
    assert pan.check(0.2) == PointStatus.READY
    assert pan.check(5.0) == PointStatus.READY
    pan.command(0.0, 5.0)
    assert pan.check(6.0) == PointStatus.TIMED_OUT


def turned(base: BasePointer, turn: float | None) -> None:
    """The base executes the turn: one sample while moving, then one standing still."""
    if turn is not None:
        base.on_odom(base.yaw + turn / 2.0, False)
        base.on_odom(math.remainder(base.yaw + turn / 2.0, math.tau), True)


def test_base_turns_to_each_angle_of_the_origin_frame_and_back():
    base = BasePointer(0.02, 5.0)
    assert not base.begin()  # no odometry yet
    assert base.on_odom(1.0, True)
    assert base.begin() and base.origin == 1.0
    turns = []
    for i, angle in enumerate((-Q, 0.0, Q)):
        turn = base.command(angle, float(i))
        turns.append(turn)
        assert base.check(i + 0.1) == PointStatus.WAIT
        turned(base, turn)
        assert base.check(i + 0.2) == PointStatus.READY
        assert base.yaw == pytest.approx(1.0 + angle)
        assert not base.disturbed()
    # Relative turns: -pi/4 from the origin, then pi/4 each.
    assert turns == pytest.approx([-Q, Q, Q])
    back = base.finish(10.0)
    assert back == pytest.approx(-Q) and base.returning
    assert base.check(10.1) == PointStatus.WAIT
    turned(base, back)
    assert base.check(10.2) == PointStatus.READY
    assert base.yaw == pytest.approx(1.0) and not base.turned_away()


def test_base_turns_the_short_way_across_pi():
    base = BasePointer(0.02, 5.0)
    base.on_odom(3.0, True)
    base.begin()
    turn = base.command(Q, 0.0)
    assert turn == pytest.approx(math.remainder(3.0 + Q - 3.0, math.tau))
    assert abs(turn) <= math.pi
    turned(base, turn)
    assert base.check(0.5) == PointStatus.READY


def test_base_already_at_the_angle_needs_no_turn():
    base = BasePointer(0.02, 5.0)
    base.on_odom(0.5, True)
    base.begin()
    assert base.command(0.01, 0.0) is None
    assert base.check(0.0) == PointStatus.READY


def test_base_ready_needs_still_and_within_tolerance():
    base = BasePointer(0.02, 2.0)
    base.on_odom(0.0, True)
    base.begin()
    base.command(Q, 0.0)
    base.on_odom(Q, False)  # passing through: not still
    assert base.check(0.5) == PointStatus.WAIT
    base.on_odom(Q + 0.05, True)  # still, but off by more than the tolerance
    assert base.check(1.0) == PointStatus.WAIT
    assert base.check(2.0) == PointStatus.TIMED_OUT


def test_base_stale_odometry_from_before_the_command_does_not_count():
    base = BasePointer(0.02, 2.0)
    base.on_odom(0.0, True)
    base.begin()
    base.command(Q, 0.0)
    base.yaw = Q  # a value that did not come with a sample after the command
    assert base.check(0.1) == PointStatus.WAIT


def test_base_disturbed_once_it_moves_after_reaching():
    base = BasePointer(0.02, 2.0)
    base.on_odom(0.0, True)
    base.begin()
    assert base.command(0.0, 0.0) is None
    assert base.check(0.0) == PointStatus.READY
    assert not base.disturbed()
    base.on_odom(0.0, False)
    assert base.disturbed()


def test_base_ignores_non_finite_odometry_and_misuse_raises():
    base = BasePointer(0.02, 2.0)
    assert not base.on_odom(math.nan, True)
    assert not base.on_odom(math.inf, True)
    assert base.yaw is None
    with pytest.raises(RuntimeError):
        base.command(0.0, 0.0)
    with pytest.raises(RuntimeError):
        base.finish(0.0)
    base.on_odom(0.0, True)
    base.begin()
    with pytest.raises(RuntimeError):
        base.check(0.0)
    with pytest.raises(ValueError):
        base.command(math.nan, 0.0)
    base.reset()
    assert base.origin is None and base.target is None and not base.turned_away()


@pytest.mark.parametrize('tolerance, timeout', [(0.0, 1.0), (0.1, -1.0), (math.nan, 1.0)])
def test_base_refuses_bad_settings(tolerance, timeout):
    with pytest.raises(ValueError):
        BasePointer(tolerance, timeout)


def test_scan_rate_counts_the_last_minute():
    rate = ScanRate()
    assert rate.per_minute(0.0) == 0.0
    for t in (1.0, 11.0, 21.0):
        rate.add(t)
    assert rate.per_minute(30.0) == 3.0
    assert rate.per_minute(61.5) == 2.0  # the scan at 1 s has left the window
    assert rate.per_minute(200.0) == 0.0
    rate.add(300.0)
    assert rate.per_minute(5.0) == 0.0  # the clock went back: start over
