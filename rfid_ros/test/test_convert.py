"""Message conversions: round trips, and what an untrusted message can hold."""

from __future__ import annotations

import math

from geometry_msgs.msg import Pose, Quaternion
import pytest

from rfid_core.kinematics import Pose2D
from rfid_ros import convert


@pytest.mark.parametrize('t', [0.0, 1.5, 1234.000000001, -3.25, 2**31 - 1.0])
def test_stamps_round_trip(t):
    assert convert.seconds(convert.stamp(t)) == pytest.approx(t, abs=1e-9)


@pytest.mark.parametrize('t, sec', [(-1e12, -(2**31)), (1e12, 2**31 - 1), (math.inf, 2**31 - 1),
                                    (-math.inf, -(2**31)), (math.nan, 0)])
def test_stamps_outside_the_message_range_are_clamped(t, sec):
    msg = convert.stamp(t)
    assert msg.sec == sec
    assert 0 <= msg.nanosec < 1_000_000_000


def test_a_stamp_just_below_a_whole_second_carries_over():
    msg = convert.stamp(1.9999999999)
    assert (msg.sec, msg.nanosec) == (2, 0)


@pytest.mark.parametrize('yaw', [0.0, 1.0, -2.5, math.pi - 1e-9])
def test_poses_round_trip(yaw):
    back = convert.pose2d(convert.pose(Pose2D(1.0, -2.0, yaw)))
    assert (back.x, back.y) == (1.0, -2.0)
    assert math.remainder(back.yaw - yaw, math.tau) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize('q', [Quaternion(x=math.nan), Quaternion(x=0.0, y=0.0, z=0.0, w=0.0),
                               Quaternion(z=math.inf, w=1.0)])
def test_a_broken_orientation_has_no_yaw(q):
    assert convert.yaw(q) is None
    assert convert.pose2d(Pose(orientation=q)) is None


def test_a_non_finite_position_has_no_pose():
    msg = convert.pose(Pose2D(0.0, 0.0, 0.0))
    msg.position.y = math.nan
    assert convert.pose2d(msg) is None


def test_a_clock_reads_as_the_seconds_of_its_time():
    from rclpy.clock import Clock, ClockType
    from rclpy.time import Time
    clock = Clock(clock_type=ClockType.ROS_TIME)
    # ROS time without a time source reads the system clock: compare with its own reading
    before = clock.now().nanoseconds
    t = convert.clock_seconds(clock)
    after = clock.now().nanoseconds
    assert before * 1e-9 <= t <= after * 1e-9

    class Fixed:
        def now(self) -> Time:
            return Time(seconds=12, nanoseconds=500_000_000)

    assert convert.clock_seconds(Fixed()) == 12.5
