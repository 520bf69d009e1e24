"""Recent odometry poses by stamp (ROS-free), to know where the robot was at a scan."""

from __future__ import annotations

from collections import deque

from rfid_core.kinematics import Pose2D


class OdomHistory:
    """A bounded history of (stamp, pose); answers "where was the robot at time t"."""

    def __init__(self, maxlen: int = 2000) -> None:
        self._items: deque[tuple[float, Pose2D]] = deque(maxlen=maxlen)

    def add(self, stamp: float, pose: Pose2D) -> None:
        """Record a pose; out-of-order stamps are ignored (odometry only moves forward)."""
        if self._items and stamp < self._items[-1][0]:
            return
        self._items.append((stamp, pose))

    @property
    def latest_stamp(self) -> float | None:
        """Stamp of the newest pose, if any."""
        return self._items[-1][0] if self._items else None

    def pose_at(self, stamp: float) -> Pose2D | None:
        """The newest pose stamped at or before ``stamp``; None if odometry has not caught
        up with ``stamp`` yet or nothing that old is kept."""
        if not self._items or self._items[-1][0] < stamp:
            return None
        best = None
        for t, pose in reversed(self._items):
            if t <= stamp:
                best = pose
                break
        return best
