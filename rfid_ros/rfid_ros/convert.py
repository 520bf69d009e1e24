"""Conversions between ROS messages and the plain values of the core modules, in one place.

Stamps become float seconds and back; orientations become a yaw and back; poses become
:class:`~rfid_core.kinematics.Pose2D`. Every conversion from a message tolerates what an
untrusted sender can put in it: a non-finite value gives None, never an exception.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Pose, Quaternion

from rfid_core.kinematics import Pose2D, yaw_from_quaternion

# builtin_interfaces/Time holds an int32 second count and a uint32 nanosecond count.
_MAX_SEC = 2**31 - 1
_MIN_SEC = -(2**31)


def seconds(stamp: TimeMsg) -> float:
    """A stamp as float seconds (may be negative: the field is signed)."""
    return stamp.sec + stamp.nanosec * 1e-9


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
