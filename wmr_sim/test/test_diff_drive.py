"""DiffDriveBase: wheel limits, the command timeout, slip and odometry noise (ROS-free)."""

from __future__ import annotations

import math

import pytest

from rfid_core.kinematics import Pose2D
from wmr_sim.diff_drive import DiffDriveBase, DriveLimits, DriveNoise, world_from_odom

DT = 0.05


def drive(base: DiffDriveBase, v: float, w: float, seconds: float, now: float = 0.0,
          every: int = 1) -> float:
    """Command (v, w) every ``every`` steps for ``seconds``; the time reached."""
    for k in range(int(round(seconds / DT))):
        if k % every == 0:
            base.cmd_vel(v, w, now)
        now += DT
        base.step(now, DT)
    return now


def test_a_straight_drive_and_a_turn_in_place_integrate_exactly():
    base = DiffDriveBase(DriveLimits(max_wheel_accel=100.0))
    drive(base, 0.2, 0.0, 2.0)
    assert (base.odom_pose.x, base.odom_pose.y) == pytest.approx((0.4, 0.0), abs=1e-12)
    t = drive(base, 0.0, 0.5, 2.0, 2.0)
    assert base.odom_pose.yaw == pytest.approx(1.0, abs=1e-12)
    assert base.odom_pose.x == pytest.approx(0.4, abs=1e-12)
    assert base.true_pose == base.odom_pose and t == pytest.approx(4.0)


def test_wheel_speeds_are_limited_keeping_the_curvature():
    limits = DriveLimits(wheel_separation=0.3, max_wheel_speed=0.5, max_wheel_accel=100.0)
    base = DiffDriveBase(limits)
    drive(base, 2.0, 2.0, 1.0)
    left, right = base.wheels
    assert max(abs(left), abs(right)) == pytest.approx(0.5)
    # Curvature w / v = 1 kept: (right - left) / L / ((right + left) / 2).
    assert (right - left) / 0.3 / ((right + left) / 2.0) == pytest.approx(1.0)


def test_wheel_accelerations_are_limited():
    base = DiffDriveBase(DriveLimits(max_wheel_accel=1.0))
    base.cmd_vel(0.5, 0.0, 0.0)
    base.step(DT, DT)
    assert base.wheels == pytest.approx((1.0 * DT, 1.0 * DT))
    assert base.linear_velocity == pytest.approx(1.0 * DT)


def test_a_command_older_than_the_timeout_is_dropped_and_the_base_stops():
    base = DiffDriveBase(DriveLimits(cmd_timeout=0.5))
    base.cmd_vel(0.2, 0.0, 0.0)
    now = 0.0
    for _ in range(40):
        now += DT
        base.step(now, DT)
    assert not base.moving and base.timeouts == 1
    # It drove about the timeout's worth (plus the ramps), not 2 s of it.
    assert 0.05 < base.odom_pose.x < 0.15


def test_a_command_repeated_within_the_timeout_keeps_the_base_going():
    base = DiffDriveBase(DriveLimits(cmd_timeout=0.5))
    drive(base, 0.2, 0.0, 4.0, every=4)
    assert base.moving and base.timeouts == 0


@pytest.mark.parametrize('v, w', [(math.nan, 0.0), (0.0, math.inf), (-math.inf, 1.0)])
def test_non_finite_commands_are_refused_and_do_not_replace_the_last(v, w):
    base = DiffDriveBase()
    assert base.cmd_vel(0.1, 0.0, 0.0) is None
    assert 'not finite' in base.cmd_vel(v, w, 0.0)
    base.step(DT, DT)
    assert all(math.isfinite(x) for x in (base.true_pose.x, base.odom_pose.x))
    assert base.moving


def test_slip_shortens_the_true_travel_but_not_the_odometry():
    base = DiffDriveBase(DriveLimits(max_wheel_accel=100.0), DriveNoise(slip=0.1))
    drive(base, 0.2, 0.0, 2.0)
    assert base.odom_pose.x == pytest.approx(0.4)
    assert base.true_pose.x == pytest.approx(0.36)


def test_odometry_noise_moves_the_odometry_only_and_depends_on_the_seed():
    noise = DriveNoise(odom_linear_stddev=0.2, odom_angular_stddev=0.2)
    a, b, c = (DiffDriveBase(noise=noise, seed=s) for s in (1, 1, 2))
    for base in (a, b, c):
        drive(base, 0.2, 0.3, 3.0)
    assert a.odom_pose == b.odom_pose != c.odom_pose
    assert a.true_pose == c.true_pose != a.odom_pose


def test_a_heading_slip_and_a_scale_error_are_drawn_at_each_start_from_standstill():
    noise = DriveNoise(distance_scale_stddev=0.1, heading_stddev=0.1)
    base = DiffDriveBase(DriveLimits(max_wheel_accel=100.0), noise, seed=3)
    drive(base, 0.2, 0.0, 1.0)
    first = base.true_pose
    assert first.yaw != 0.0 and base.odom_pose.yaw == 0.0
    assert math.hypot(first.x, first.y) != pytest.approx(0.2)
    drive(base, 0.2, 0.0, 1.0, 1.0)
    assert base.true_pose.yaw == first.yaw  # still moving: no new draw
    drive(base, 0.0, 0.0, 1.0, 2.0)
    drive(base, 0.2, 0.0, 1.0, 3.0)
    assert base.true_pose.yaw != first.yaw


@pytest.mark.parametrize('bad', [dict(wheel_separation=0.0), dict(max_wheel_speed=math.nan),
                                 dict(max_wheel_accel=-1.0), dict(cmd_timeout=math.inf)])
def test_limits_refuse_values_that_would_break_the_base(bad):
    with pytest.raises(ValueError):
        DriveLimits(**bad)


@pytest.mark.parametrize('bad', [dict(slip=0.95), dict(slip=-0.1), dict(heading_stddev=math.nan),
                                 dict(odom_linear_stddev=2.0)])
def test_noise_refuses_values_that_would_break_the_base(bad):
    with pytest.raises(ValueError):
        DriveNoise(**bad)


@pytest.mark.parametrize('truth, odom', [
    (Pose2D(1.0, 2.0, 0.5), Pose2D(0.3, -0.2, 0.1)),
    (Pose2D(-3.0, 0.5, -2.9), Pose2D(1.0, 1.0, 3.0)),
    (Pose2D(0.0, 0.0, 0.0), Pose2D(0.0, 0.0, 0.0))])
def test_world_to_odom_composed_with_odometry_is_the_truth(truth, odom):
    w = world_from_odom(truth, odom)
    x, y = w.to_world(odom.x, odom.y)
    assert (x, y) == pytest.approx((truth.x, truth.y), abs=1e-12)
    assert math.remainder(w.yaw + odom.yaw - truth.yaw, 2 * math.pi) == pytest.approx(0.0,
                                                                                      abs=1e-12)
