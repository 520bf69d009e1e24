"""The robot's own geometry (ROS-free): its footprint and the antenna's mount on the base.

A robot is a disc of ``footprint_radius`` about ``base_link`` (0: a point, the paper's robot).
The antenna sits at ``(x, y)`` on the base, its boresight ``yaw`` from the base's x axis
(REP 103: m, rad, x forward, y left, CCW positive). A scan's reads are taken in the antenna
frame; :func:`to_base` re-expresses an estimate made there (range, bearing, their stddevs, the
range's lower bound and the position) in the base frame, and :func:`position_covariance` /
:func:`in_frame` give the tag's position and its covariance in the base frame and in a fixed
one (odometry) to first order (the Jacobian of the polar-to-Cartesian map).

The footprint and the mount are declared here once (:func:`footprint_setting`,
:class:`AntennaMount`): the robot file, the planner and the localizer take them from here.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from rfid_core.kinematics import Pose2D
from rfid_core.settings import setting, validate
from rfid_core.units import wrap_angle

# The antenna's TF frame (child of the base frame), as the localizer publishes it.
ANTENNA_FRAME = 'rfid_antenna'
# Largest footprint radius and mount offset accepted (m): a wheeled robot, not a building.
MAX_RADIUS = 2.0


def footprint_setting() -> Any:
    """The dataclass field of the footprint's radius (the one declaration of it)."""
    return setting(0.0, "Radius of the robot's footprint about the base frame (m): the stop "
                   'radius eps, the stand-off and the clearance are measured from its edge; '
                   "0: a point robot (the paper's).", 0.0, MAX_RADIUS)


def antenna_x_setting() -> Any:
    """The dataclass field of the antenna's forward position (the one declaration of it)."""
    return setting(0.0, "The antenna's position ahead of the base frame's origin (m).",
                   -MAX_RADIUS, MAX_RADIUS)


def antenna_y_setting() -> Any:
    """The dataclass field of the antenna's leftward position."""
    return setting(0.0, "The antenna's position left of the base frame's origin (m).",
                   -MAX_RADIUS, MAX_RADIUS)


def antenna_yaw_setting() -> Any:
    """The dataclass field of the antenna's boresight."""
    return setting(0.0, "The antenna's boresight from the base's x axis (rad, CCW "
                   "positive): the reads' angle 0.", -math.pi, math.pi)


@dataclass(frozen=True)
class AntennaMount:
    """Where the antenna sits on the base and where it looks (base frame)."""

    x: float = antenna_x_setting()
    y: float = antenna_y_setting()
    yaw: float = antenna_yaw_setting()

    def __post_init__(self) -> None:
        validate(self)

    @property
    def at_origin(self) -> bool:
        """The antenna at the base frame's origin, looking ahead: the frames are one."""
        return self.x == 0.0 and self.y == 0.0 and self.yaw == 0.0

    @property
    def offset(self) -> float:
        """The antenna's distance from the base frame's origin (m)."""
        return math.hypot(self.x, self.y)

    def antenna_pose(self, base: Pose2D) -> Pose2D:
        """The antenna's pose in the frame ``base`` (the base's pose) is given in."""
        if self.at_origin:
            return base
        x, y = base.to_world(self.x, self.y)
        return Pose2D(x, y, wrap_angle(base.yaw + self.yaw))


def body_ahead_of_antenna(footprint_radius: float, x: float, y: float = 0.0,
                          yaw: float = 0.0, half_angle: float = math.pi / 2) -> float:
    """How much nearer (m) the body can be than the antenna to a tag within ``half_angle``
    of the antenna's boresight: such a tag ``d`` from the antenna is at least ``d`` less this
    from the footprint.

    The footprint is a disc of ``footprint_radius`` ``R`` about the base's origin. For an
    antenna at ``(x, 0)``, ``x >= 0``, looking ahead, a tag at ``d`` and ``phi`` off the
    boresight is ``sqrt(x^2 + d^2 + 2 x d cos(phi))`` from the disc's centre; less ``R``, it
    is nearer the disc than ``d`` by at most ``R - x cos(phi)`` (the limit far away), so by
    ``R - x cos(half_angle)`` within the cone: ``R`` for an antenna at the centre,
    ``R (1 - cos 45 deg)`` for one on the front edge of a scan 45 deg each way, never below 0.
    An antenna off the axis, looking elsewhere or behind the centre gets ``R``. A disc turning
    in place covers itself, so the bound holds after any turn; a drive of ``s`` takes ``s``
    off it.
    """
    r = footprint_radius
    if y != 0.0 or yaw != 0.0 or x <= 0.0:
        return r
    return max(0.0, r - x * math.cos(min(abs(half_angle), math.pi / 2)))


@dataclass(frozen=True)
class PolarEstimate:
    """A target seen from a frame: range (m), bearing (rad), their stddevs, the range's lower
    bound (NaN: none) and the position (m)."""

    range: float
    bearing: float
    range_stddev: float
    bearing_stddev: float
    range_lower: float
    x: float
    y: float


def polar_covariance(r: float, bearing: float, range_stddev: float,
                     bearing_stddev: float) -> np.ndarray:
    """The 2x2 covariance of the point at ``(r, bearing)`` with independent range and bearing
    errors, to first order: ``J diag(sr^2, sb^2) J^T`` with J the polar-to-Cartesian
    Jacobian."""
    c, s = math.cos(bearing), math.sin(bearing)
    jac = np.array([[c, -r * s], [s, r * c]])
    return jac @ np.diag([range_stddev ** 2, bearing_stddev ** 2]) @ jac.T


def rotate_covariance(cov: np.ndarray, yaw: float) -> np.ndarray:
    """A 2x2 covariance expressed in a frame rotated by ``-yaw`` (``R cov R^T``)."""
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    return rot @ np.asarray(cov, dtype=float) @ rot.T


def polar_stddevs(x: float, y: float, cov: np.ndarray) -> tuple[float, float]:
    """Range and bearing stddevs of a point at ``(x, y)`` with covariance ``cov``, to first
    order; at the origin the bearing is unknown (pi) and the range's stddev is the largest
    axis's."""
    cov = np.asarray(cov, dtype=float)
    r = math.hypot(x, y)
    if r < 1e-9:
        return math.sqrt(max(0.0, float(np.linalg.eigvalsh(cov)[-1]))), math.pi
    jac = np.array([[x / r, y / r], [-y / r ** 2, x / r ** 2]])
    polar = jac @ cov @ jac.T
    return math.sqrt(max(0.0, polar[0, 0])), math.sqrt(max(0.0, polar[1, 1]))


def to_base(mount: AntennaMount, e: PolarEstimate) -> PolarEstimate:
    """An estimate made in the antenna frame, in the base frame.

    The position is moved by the mount; the stddevs follow by the Jacobians (antenna polar
    -> Cartesian, rotated by the mount's yaw, -> base polar); the range's lower bound moves
    with the estimate, as its range does: the point at the lower bound along the estimate's
    bearing, seen from the base's origin (at most the range). The triangle inequality's
    ``lower - offset`` would hold for a tag anywhere about the antenna; a tag the antenna
    heard is in front of it, and for an antenna ahead of the origin that bound would be
    ``2 x`` short of the tag straight ahead, which stops the planner's near-edge clamp a
    body's depth early. At the origin the estimate is returned as it is.
    """
    if mount.at_origin:
        return e
    place = mount.antenna_pose(Pose2D())
    # The point (range, bearing) and the position are moved apart: an estimator's position
    # (a belief's mean) need not be the point of its range and bearing.
    x, y = place.to_world(e.range * math.cos(e.bearing), e.range * math.sin(e.bearing))
    cov = rotate_covariance(polar_covariance(e.range, e.bearing, e.range_stddev,
                                             e.bearing_stddev), mount.yaw)
    sr, sb = polar_stddevs(x, y, cov)
    r = math.hypot(x, y)
    lower = e.range_lower
    if not math.isnan(lower):
        lx, ly = place.to_world(lower * math.cos(e.bearing), lower * math.sin(e.bearing))
        lower = min(r, math.hypot(lx, ly))
    px, py = place.to_world(e.x, e.y)
    return PolarEstimate(r, math.atan2(y, x), sr, sb, lower, px, py)


def position_covariance(e: PolarEstimate) -> np.ndarray:
    """The 2x2 covariance of the estimate's position in its own frame."""
    return polar_covariance(e.range, e.bearing, e.range_stddev, e.bearing_stddev)


def in_frame(pose: Pose2D, e: PolarEstimate) -> tuple[float, float, np.ndarray]:
    """The position of an estimate seen from ``pose`` (the base's pose in a fixed frame, e.g.
    odometry) and its 2x2 covariance, in that fixed frame (the pose taken as exact)."""
    x, y = pose.to_world(e.x, e.y)
    return x, y, rotate_covariance(position_covariance(e), pose.yaw)


@dataclass(frozen=True)
class RobotGeometry:
    """The robot's footprint and antenna mount, as the robot file states them."""

    footprint_radius: float = footprint_setting()
    antenna: AntennaMount = AntennaMount()

    def __post_init__(self) -> None:
        validate(self)
        if not isinstance(self.antenna, AntennaMount):
            raise ValueError(f'antenna must be an AntennaMount, got {self.antenna!r}')


# The robot file's keys of the geometry (its `robot:` section), with their defaults.
ROBOT_FILE_KEYS = {'footprint_radius': 0.0, 'antenna_x': 0.0, 'antenna_y': 0.0,
                   'antenna_yaw': 0.0}


def robot_geometry(section: dict[str, Any]) -> RobotGeometry:
    """The geometry of a robot file's ``robot`` section (keys :data:`ROBOT_FILE_KEYS`; those
    absent take their defaults); ValueError naming the key and what is wrong."""
    values = {k: section.get(k, v) for k, v in ROBOT_FILE_KEYS.items()}
    try:
        antenna = AntennaMount(values['antenna_x'], values['antenna_y'], values['antenna_yaw'])
    except ValueError as err:
        raise ValueError(f'antenna_{err}') from None
    return RobotGeometry(values['footprint_radius'], antenna)
