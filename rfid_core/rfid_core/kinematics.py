"""Turn-then-drive unicycle kinematics in REP 103, and the paper's equations (2.2)/(2.3).

A control window turns the robot in place by ``heading`` (rad, CCW positive) and then
drives ``distance`` (m, >= 0) straight ahead. The target is static in the world; seen
from the robot it moves. The paper states its step in the frame of step k; the frame that
matters to the next step is the one the robot has *after* turning, so
:func:`relative_after` re-expresses the target there (see the paper notes).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from rfid_core.units import wrap_angle


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position (m) and yaw (rad) in a fixed frame."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def compose_motion(self, heading: float, distance: float) -> Pose2D:
        """Pose after turning by ``heading`` then driving ``distance`` forward."""
        yaw = wrap_angle(self.yaw + heading)
        return Pose2D(self.x + distance * math.cos(yaw), self.y + distance * math.sin(yaw), yaw)

    def to_local(self, x: float, y: float) -> tuple[float, float]:
        """A fixed-frame point expressed in this pose's body frame."""
        dx, dy = x - self.x, y - self.y
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return c * dx + s * dy, -s * dx + c * dy

    def to_world(self, x: float, y: float) -> tuple[float, float]:
        """A body-frame point expressed in the fixed frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * x - s * y, self.y + s * x + c * y


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rad) of a rotation quaternion; the rotation about z of a planar pose."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def polar_to_xy(r, bearing):
    """Range/bearing (m, rad) to x/y (m); works on scalars and numpy arrays."""
    return r * np.cos(bearing), r * np.sin(bearing)


def relative_after(r, bearing, heading, distance):
    """Target range/bearing in the robot frame after one turn-then-drive window.

    Vectorised over numpy arrays (broadcasting). ``bearing`` is the target's bearing before
    the window; the returned bearing is measured from the robot's new heading.
    """
    rel = np.asarray(bearing) - np.asarray(heading)
    x = r * np.cos(rel) - distance
    y = r * np.sin(rel)
    return np.hypot(x, y), np.arctan2(y, x)


def target_in_base(pose: Pose2D, target_x: float, target_y: float) -> tuple[float, float]:
    """Range and bearing of a world point seen from ``pose`` (for truth reporting)."""
    x, y = pose.to_local(target_x, target_y)
    return math.hypot(x, y), wrap_angle(math.atan2(y, x))
