import math

import pytest

from rfid_core.kinematics import Pose2D
from wmr_sim.robot import ActuationNoise, RobotLimits, SimRobot


def run(robot: SimRobot, until: float, dt: float = 0.05, t0: float = 0.0) -> float:
    t = t0
    while t < until - 1e-9:
        t += dt
        robot.step(t, dt)
    return t


def test_turn_then_drive_lands_where_the_kinematics_say():
    robot = SimRobot(RobotLimits(max_speed=0.25, max_turn_rate=1.0))
    robot.command(-math.pi / 2, 1.0, 10.0, now=0.0)
    run(robot, 10.0)
    expected = Pose2D().compose_motion(-math.pi / 2, 1.0)
    assert robot.odom_pose.x == pytest.approx(expected.x, abs=1e-9)
    assert robot.odom_pose.y == pytest.approx(expected.y, abs=1e-9)
    assert robot.odom_pose.yaw == pytest.approx(expected.yaw, abs=1e-9)
    assert robot.true_pose == robot.odom_pose
    assert not robot.moving


def test_limits_truncate_at_the_window_end():
    robot = SimRobot(RobotLimits(max_speed=0.1, max_turn_rate=1.0))
    robot.command(0.0, 5.0, 10.0, now=0.0)
    run(robot, 20.0)
    # 10 s at 0.1 m/s: 1 m of the 5 m asked for, and stopped.
    assert robot.odom_pose.x == pytest.approx(1.0, abs=1e-6)
    assert not robot.moving and robot.linear_velocity == 0.0


def test_turn_rate_limit_delays_the_drive():
    robot = SimRobot(RobotLimits(max_speed=1.0, max_turn_rate=0.5))
    robot.command(1.0, 1.0, 10.0, now=0.0)
    run(robot, 1.0)
    assert robot.odom_pose.yaw == pytest.approx(0.5, abs=1e-9)
    assert math.hypot(robot.odom_pose.x, robot.odom_pose.y) == pytest.approx(0.0)


@pytest.mark.parametrize('heading, distance, duration', [
    (math.nan, 1.0, 10.0), (0.0, -0.1, 10.0), (0.0, math.inf, 10.0), (4.0, 1.0, 10.0),
    (0.0, 1.0, 0.0)])
def test_unsafe_commands_are_refused(heading, distance, duration):
    robot = SimRobot()
    with pytest.raises(ValueError):
        robot.command(heading, distance, duration, now=0.0)
    assert not robot.moving


def test_stop_halts_mid_window():
    robot = SimRobot(RobotLimits(max_speed=0.2))
    robot.command(0.0, 2.0, 10.0, now=0.0)
    run(robot, 2.0)
    robot.stop()
    x = robot.odom_pose.x
    run(robot, 5.0, t0=2.0)
    assert robot.odom_pose.x == x == pytest.approx(0.4)


def test_actuation_noise_moves_the_truth_not_the_odometry():
    robot = SimRobot(noise=ActuationNoise(0.1, 0.1), seed=5)
    robot.command(0.0, 1.0, 10.0, now=0.0)
    run(robot, 10.0)
    assert robot.odom_pose.x == pytest.approx(1.0)
    assert robot.true_pose != robot.odom_pose
    again = SimRobot(noise=ActuationNoise(0.1, 0.1), seed=5)
    again.command(0.0, 1.0, 10.0, now=0.0)
    run(again, 10.0)
    assert again.true_pose == robot.true_pose
