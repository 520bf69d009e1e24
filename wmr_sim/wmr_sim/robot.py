"""A turn-then-drive unicycle that executes control windows in simulated time (ROS-free).

Each window turns the robot in place by ``heading`` at up to ``max_turn_rate``, then drives
``distance`` at up to ``max_speed``; whatever does not fit in the window is dropped, so the
robot always stands still when its window ends. Odometry integrates what the wheels were
told to do; the true pose integrates what they actually did, which differs by the optional
actuation noise (a per-window distance scale error and heading error), the way a real base
drifts.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from rfid_core.kinematics import Pose2D
from rfid_core.units import wrap_angle


@dataclass(frozen=True)
class RobotLimits:
    """Actuation limits of the base."""

    max_speed: float = 0.25        # m/s
    max_turn_rate: float = 1.0     # rad/s

    def __post_init__(self) -> None:
        for name in ('max_speed', 'max_turn_rate'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be finite and positive, got {value}')


@dataclass(frozen=True)
class ActuationNoise:
    """Per-window actuation errors: distance scale (fraction) and heading (rad) stddevs."""

    distance_scale_stddev: float = 0.0
    heading_stddev: float = 0.0

    def __post_init__(self) -> None:
        for name in ('distance_scale_stddev', 'heading_stddev'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'{name} must be finite and >= 0, got {value}')


@dataclass(frozen=True)
class Window:
    """A motion being executed: turn, then drive, before ``end``."""

    heading: float
    distance: float
    start: float
    end: float
    true_distance: float


class SimRobot:
    """The simulated base: accepts windows, integrates them, reports odometry and truth."""

    def __init__(self, limits: RobotLimits = RobotLimits(),
                 noise: ActuationNoise = ActuationNoise(), start: Pose2D = Pose2D(),
                 seed: int = 0) -> None:
        self.limits = limits
        self.noise = noise
        self.true_pose = start
        self.odom_pose = Pose2D()
        self._rng = np.random.default_rng(seed)
        self._window: Window | None = None
        self._done_turn = 0.0   # commanded turn already executed in this window
        self._done_drive = 0.0  # commanded distance already executed in this window
        self.linear_velocity = 0.0
        self.angular_velocity = 0.0
        self.path_length = 0.0
        self.paused = False

    @property
    def moving(self) -> bool:
        """True while a window is being executed (not paused)."""
        return self._window is not None and not self.paused

    @property
    def window(self) -> Window | None:
        """The window in progress (paused or not), None when standing still."""
        return self._window

    def pause(self, paused: bool = True) -> None:
        """Stand still at once but keep the window (``paused`` False: go on with it). A
        paused window still ends at its end: the time it was paused is lost, never added."""
        self.paused = paused
        if paused:
            self.linear_velocity = 0.0
            self.angular_velocity = 0.0

    def command(self, heading: float, distance: float, duration: float, now: float) -> None:
        """Start a window at ``now`` (it ends at ``now + duration``), replacing any window in
        progress.

        Raises ValueError for a command no base should execute (non-finite values, a
        negative distance or duration, a turn outside [-pi, pi]).
        """
        values = {'heading': heading, 'distance': distance, 'duration': duration, 'now': now}
        for name, value in values.items():
            if not math.isfinite(value):
                raise ValueError(f'{name} is not finite ({value})')
        if distance < 0.0:
            raise ValueError(f'distance must be >= 0, got {distance}')
        if duration <= 0.0:
            raise ValueError(f'duration must be positive, got {duration}')
        if abs(heading) > math.pi + 1e-9:
            raise ValueError(f'heading must be within [-pi, pi], got {heading}')
        scale = 1.0 + self._rng.normal(0.0, self.noise.distance_scale_stddev) \
            if self.noise.distance_scale_stddev > 0.0 else 1.0
        turn_error = self._rng.normal(0.0, self.noise.heading_stddev) \
            if self.noise.heading_stddev > 0.0 else 0.0
        self._window = Window(heading, distance, now, now + duration,
                              max(0.0, distance * scale))
        # The heading error is a slip the odometry never sees: the truth takes it at once.
        self.true_pose = Pose2D(self.true_pose.x, self.true_pose.y,
                                wrap_angle(self.true_pose.yaw + turn_error))
        self._done_turn = 0.0
        self._done_drive = 0.0
        self.paused = False

    def stop(self) -> None:
        """Abandon the window in progress and stand still."""
        self._window = None
        self.paused = False
        self.linear_velocity = 0.0
        self.angular_velocity = 0.0

    def step(self, now: float, dt: float) -> None:
        """Advance the simulation by ``dt`` seconds ending at ``now``."""
        w = self._window
        if w is None:
            return
        if self.paused:
            if now >= w.end - 1e-9:
                self.stop()
            return
        budget = min(dt, max(0.0, w.end - (now - dt)))
        turn_left = w.heading - self._done_turn
        rate = self.limits.max_turn_rate
        turn = math.copysign(min(abs(turn_left), rate * budget), turn_left)
        budget -= abs(turn) / rate
        drive = 0.0
        if abs(w.heading - self._done_turn - turn) < 1e-12 and budget > 0.0:
            drive = min(w.distance - self._done_drive, self.limits.max_speed * budget)
        self._apply(w, turn, drive, dt)
        finished = (abs(w.heading - self._done_turn) < 1e-12
                    and w.distance - self._done_drive < 1e-12)
        if finished or now >= w.end - 1e-9:
            self.stop()

    def _apply(self, w: Window, turn: float, drive: float, dt: float) -> None:
        true_turn = turn
        true_drive = drive * (w.true_distance / w.distance) if w.distance > 0.0 else 0.0
        self._done_turn += turn
        self._done_drive += drive
        self.odom_pose = self.odom_pose.compose_motion(turn, drive)
        self.true_pose = self.true_pose.compose_motion(true_turn, true_drive)
        self.path_length += abs(true_drive)
        self.linear_velocity = drive / dt if dt > 0.0 else 0.0
        self.angular_velocity = turn / dt if dt > 0.0 else 0.0
