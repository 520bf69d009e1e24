"""Conversions between ROS messages and the plain values of the core modules, in one place.

Stamps become float seconds and back; orientations become a yaw and back; poses become
:class:`~rfid_core.kinematics.Pose2D`. Every conversion from a message tolerates what an
untrusted sender can put in it: a non-finite value gives None, never an exception.
"""

from __future__ import annotations

from collections.abc import Sequence
import math

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import (
    Pose,
    PoseWithCovarianceStamped,
    Quaternion,
    Transform,
    TransformStamped,
)

from rfid_core.kinematics import Pose2D, yaw_from_quaternion

# builtin_interfaces/Time holds an int32 second count and a uint32 nanosecond count.
_MAX_SEC = 2**31 - 1
_MIN_SEC = -(2**31)


def seconds(stamp: TimeMsg) -> float:
    """A stamp as float seconds (may be negative: the field is signed)."""
    return stamp.sec + stamp.nanosec * 1e-9


def clock_seconds(clock: object) -> float:
    """What an rclpy clock (a node's ``get_clock()``, a steady clock) reads now, in float
    seconds."""
    return clock.now().nanoseconds * 1e-9  # type: ignore[attr-defined]


def nanoseconds(stamp: TimeMsg) -> int:
    """A stamp as integer nanoseconds, exactly (two stamps compare equal only so)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def stamp(t: float) -> TimeMsg:
    """Float seconds as a stamp, clamped to what the message can hold.

    rclpy's ``Time`` refuses negative times; a stamp derived from an untrusted one (a read
    stamped before 1970) must still be publishable, so the range is handled here.
    """
    if not math.isfinite(t):
        t = 0.0 if math.isnan(t) else (float(_MAX_SEC) if t > 0 else float(_MIN_SEC))
    t = min(max(t, float(_MIN_SEC)), float(_MAX_SEC))
    sec = math.floor(t)
    nanosec = int(round((t - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    if sec > _MAX_SEC:
        sec, nanosec = _MAX_SEC, 999_999_999
    return TimeMsg(sec=int(sec), nanosec=nanosec)


def yaw(q: Quaternion) -> float | None:
    """The yaw of an orientation, None when any component is not finite or all are zero."""
    values = (q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in values) or not any(values):
        return None
    return yaw_from_quaternion(*values)


def quaternion(yaw_angle: float) -> Quaternion:
    """The orientation of a planar heading."""
    return Quaternion(z=math.sin(yaw_angle / 2.0), w=math.cos(yaw_angle / 2.0))


def pose2d(pose: Pose) -> Pose2D | None:
    """A planar pose from a Pose, None when it holds a non-finite value."""
    p = pose.position
    heading = yaw(pose.orientation)
    if heading is None or not (math.isfinite(p.x) and math.isfinite(p.y)):
        return None
    return Pose2D(p.x, p.y, heading)


def pose(p: Pose2D) -> Pose:
    """A Pose (z = 0) from a planar pose."""
    out = Pose()
    out.position.x, out.position.y = float(p.x), float(p.y)
    out.orientation = quaternion(p.yaw)
    return out


# Variance (rad^2) of the orientation of a point estimate: not estimated, so a value no
# consumer takes for information (the tag's height is the plane's, z variance 0).
UNKNOWN_ORIENTATION_VARIANCE = 1e6


def pose_with_covariance(x: float, y: float, cov: Sequence[Sequence[float]], frame_id: str,
                         time: TimeMsg) -> PoseWithCovarianceStamped:
    """A planar point and its 2x2 position covariance (m^2) as PoseWithCovarianceStamped (z
    0, identity orientation, whose variances say it is unknown)."""
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = time
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
    msg.pose.pose.orientation.w = 1.0
    c = [0.0] * 36
    c[0], c[1], c[6], c[7] = (float(cov[0][0]), float(cov[0][1]), float(cov[1][0]),
                              float(cov[1][1]))
    c[21] = c[28] = c[35] = UNKNOWN_ORIENTATION_VARIANCE
    msg.pose.covariance = c
    return msg


def transform(parent: str, child: str, p: Pose2D, time: TimeMsg) -> TransformStamped:
    """The planar transform ``parent -> child`` placing ``child`` at ``p``."""
    t = TransformStamped()
    t.header.stamp = time
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y = float(p.x), float(p.y)
    t.transform.rotation = quaternion(p.yaw)
    return t


def transform_pose2d(t: Transform) -> Pose2D | None:
    """The planar part of a Transform (its yaw), None when it holds a non-finite value."""
    v = t.translation
    heading = yaw(t.rotation)
    if heading is None or not (math.isfinite(v.x) and math.isfinite(v.y)):
        return None
    return Pose2D(v.x, v.y, heading)
