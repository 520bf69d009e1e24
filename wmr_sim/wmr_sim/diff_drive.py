"""A differential-drive base in simulated time (ROS-free), the way Gazebo and
diff_drive_controller drive one.

The base holds the last velocity command (m/s forward, rad/s CCW) and drops it after
``cmd_timeout`` (0.5 s, as diff_drive_controller), so a base whose commander falls silent
stops by itself. Each step turns the command into wheel speeds, limits each wheel's speed
(scaling both, so the curvature is kept) and acceleration, and integrates (midpoint rule,
exact for a turn in place and a straight drive):

- odometry from what the wheels turned (their encoders), with optional per-step noise;
- the true pose from what the wheels made good on the ground: less ``slip`` (a fraction of
  every wheel's travel), times a distance scale error drawn each time the base starts moving
  from standstill (``distance_scale_stddev``), and turned by a heading slip drawn then too
  (``heading_stddev``) that the odometry never sees, the way a real base drifts.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from rfid_core.kinematics import Pose2D
from rfid_core.settings import setting, validate
from rfid_core.units import wrap_angle


@dataclass(frozen=True)
class DriveLimits:
    """Geometry and limits of the base (the simulator node's parameters of the same names;
    its ``cmd_timeout`` is wall clock, this one the clock the base steps on)."""

    wheel_separation: float = setting(0.30, 'Distance between the wheels (m).', 0.01, 5.0)
    max_wheel_speed: float = setting(
        0.5, 'Top rim speed of a wheel (m/s): the top forward speed; turning in place, '
        '2 * max_wheel_speed / wheel_separation rad/s.', 1e-3, 10.0)
    max_wheel_accel: float = setting(
        2.0, 'Top rim acceleration of a wheel (m/s^2).', 1e-3, 100.0)
    cmd_timeout: float = setting(
        0.5, 'A velocity command older than this (s) is dropped and the base stops.', 0.0,
        lo_open=True)

    def __post_init__(self) -> None:
        validate(self)

    @property
    def max_linear_speed(self) -> float:
        """Top forward speed (m/s)."""
        return self.max_wheel_speed

    @property
    def max_angular_speed(self) -> float:
        """Top turn rate in place (rad/s)."""
        return 2.0 * self.max_wheel_speed / self.wheel_separation


@dataclass(frozen=True)
class DriveNoise:
    """Slip (truth only) and odometry noise (odometry only); all zero: an ideal base."""

    distance_scale_stddev: float = setting(
        0.0, 'Stddev of the distance scale error drawn at each start from standstill '
        '(fraction, truth only).', 0.0, 1.0)
    heading_stddev: float = setting(
        0.0, 'Stddev of the heading slip at each start from standstill (rad, truth only).',
        0.0, 1.0)
    slip: float = setting(
        0.0, 'Fraction of every wheel travel lost to slip (truth only).', 0.0, 0.9)
    odom_linear_stddev: float = setting(
        0.0, 'Odometry noise: stddev of each step travel error (fraction, odometry only).',
        0.0, 1.0)
    odom_angular_stddev: float = setting(
        0.0, 'Odometry noise: stddev of each step turn error (fraction, odometry only).',
        0.0, 1.0)

    def __post_init__(self) -> None:
        validate(self)


class DiffDriveBase:
    """The simulated base: takes velocity commands, steps, reports odometry and truth."""

    def __init__(self, limits: DriveLimits = DriveLimits(), noise: DriveNoise = DriveNoise(),
                 start: Pose2D = Pose2D(), seed: int = 0) -> None:
        self.limits = limits
        self.noise = noise
        self.true_pose = start
        self.odom_pose = Pose2D()
        self._rng = np.random.default_rng(seed)
        self._cmd = (0.0, 0.0)
        self._cmd_at = -math.inf
        self.wheels = (0.0, 0.0)       # left, right rim speeds (m/s)
        self._scale = 1.0
        self.linear_velocity = 0.0     # as odometry measures it
        self.angular_velocity = 0.0
        self.path_length = 0.0
        self.timeouts = 0

    @property
    def moving(self) -> bool:
        """True while a wheel turns."""
        return self.wheels != (0.0, 0.0)

    def cmd_vel(self, linear: float, angular: float, now: float) -> str | None:
        """A velocity command at ``now``; the reason it is refused (non-finite), or None."""
        if not (math.isfinite(linear) and math.isfinite(angular) and math.isfinite(now)):
            return f'cmd_vel ({linear}, {angular}) refused: not finite'
        self._cmd = (float(linear), float(angular))
        self._cmd_at = now
        return None

    def stop(self) -> None:
        """Drop the command (the wheels still decelerate within their limits)."""
        self._cmd = (0.0, 0.0)

    def wanted_wheels(self, now: float) -> tuple[float, float]:
        """Rim speeds the held command asks for, within the speed limit (curvature kept)."""
        if now - self._cmd_at > self.limits.cmd_timeout + 1e-9:
            if self._cmd != (0.0, 0.0):
                self.timeouts += 1
            self._cmd = (0.0, 0.0)
        v, w = self._cmd
        half = 0.5 * self.limits.wheel_separation * w
        left, right = v - half, v + half
        top = max(abs(left), abs(right))
        if top > self.limits.max_wheel_speed:
            k = self.limits.max_wheel_speed / top
            left, right = left * k, right * k
        return left, right

    def step(self, now: float, dt: float) -> None:
        """Advance by ``dt`` seconds ending at ``now``."""
        if not (dt > 0.0 and math.isfinite(dt)):
            return
        want = self.wanted_wheels(now - dt)
        limit = self.limits.max_wheel_accel * dt
        was_still = not self.moving
        left, right = (cur + max(-limit, min(limit, w - cur))
                       for cur, w in zip(self.wheels, want, strict=True))
        self.wheels = (left, right)
        if not self.moving:
            self.linear_velocity = self.angular_velocity = 0.0
            return
        if was_still:
            self._start()
        travel = 0.5 * (left + right) * dt
        turn = (right - left) / self.limits.wheel_separation * dt
        n = self.noise
        odom_travel = travel * (1.0 + self._normal(n.odom_linear_stddev))
        odom_turn = turn * (1.0 + self._normal(n.odom_angular_stddev))
        self.odom_pose = _integrate(self.odom_pose, odom_travel, odom_turn)
        kept = 1.0 - n.slip
        true_travel = travel * kept * self._scale
        self.true_pose = _integrate(self.true_pose, true_travel, turn * kept)
        self.path_length += abs(true_travel)
        self.linear_velocity = odom_travel / dt
        self.angular_velocity = odom_turn / dt

    def _start(self) -> None:
        n = self.noise
        self._scale = max(0.0, 1.0 + self._normal(n.distance_scale_stddev))
        slip = self._normal(n.heading_stddev)
        if slip:
            self.true_pose = Pose2D(self.true_pose.x, self.true_pose.y,
                                    wrap_angle(self.true_pose.yaw + slip))

    def _normal(self, stddev: float) -> float:
        # No draw when off: an ideal base leaves the generator where it was.
        return float(self._rng.normal(0.0, stddev)) if stddev > 0.0 else 0.0


def _integrate(p: Pose2D, travel: float, turn: float) -> Pose2D:
    """Travel ``travel`` along the heading halfway through ``turn`` (midpoint rule)."""
    mid = p.yaw + 0.5 * turn
    return Pose2D(p.x + travel * math.cos(mid), p.y + travel * math.sin(mid),
                  wrap_angle(p.yaw + turn))


def world_from_odom(truth: Pose2D, odom: Pose2D) -> Pose2D:
    """The pose of the odometry frame in the world: ``truth`` composed with the inverse of
    ``odom``, so world -> odom -> base_link places the robot at its true pose."""
    yaw = wrap_angle(truth.yaw - odom.yaw)
    c, s = math.cos(yaw), math.sin(yaw)
    return Pose2D(truth.x - (c * odom.x - s * odom.y), truth.y - (s * odom.x + c * odom.y), yaw)
