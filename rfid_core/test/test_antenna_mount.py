"""The robot's geometry: the antenna mount's transform of an estimate (its position, stddevs
and lower bound), the covariances, and the robot file's refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.geometry import (
    AntennaMount,
    body_ahead_of_antenna,
    in_frame,
    polar_covariance,
    polar_stddevs,
    PolarEstimate,
    robot_geometry,
    RobotGeometry,
    rotate_covariance,
    to_base,
)
from rfid_core.kinematics import Pose2D


def _estimate(r: float, b: float, sr: float = 0.05, sb: float = 0.1,
              lower: float = math.nan) -> PolarEstimate:
    return PolarEstimate(r, b, sr, sb, lower, r * math.cos(b), r * math.sin(b))


def test_at_the_origin_the_estimate_is_the_same_object():
    e = _estimate(1.2, 0.3)
    assert to_base(AntennaMount(), e) is e


def test_a_forward_antenna_adds_its_offset_to_a_tag_straight_ahead():
    # The antenna 0.2 m ahead of base_link: a tag 1 m ahead of it is 1.2 m from the base;
    # the bearing's stddev shrinks as the range grows (the same lateral spread).
    b = to_base(AntennaMount(x=0.2), _estimate(1.0, 0.0, 0.05, 0.1, lower=0.9))
    assert (b.range, b.bearing, b.x, b.y) == pytest.approx((1.2, 0.0, 1.2, 0.0))
    assert b.range_stddev == pytest.approx(0.05)
    assert b.bearing_stddev == pytest.approx(0.1 * 1.0 / 1.2)
    # the lower bound moves with the estimate: 0.9 m ahead of the antenna is 1.1 m ahead of
    # the base (the triangle inequality's 0.7 would be a body's depth short)
    assert b.range_lower == pytest.approx(1.1)


def test_a_turned_antenna_turns_the_bearing_rep103():
    # Looking left (yaw +pi/2, CCW), 0.1 m left of base_link: a tag ahead of the antenna is to
    # the robot's left, a positive bearing.
    b = to_base(AntennaMount(y=0.1, yaw=math.pi / 2), _estimate(1.0, 0.0))
    assert (b.x, b.y) == pytest.approx((0.0, 1.1), abs=1e-12)
    assert b.bearing == pytest.approx(math.pi / 2)
    assert b.range == pytest.approx(1.1)


def test_the_position_is_moved_as_the_point_of_range_and_bearing():
    mount = AntennaMount(0.15, -0.05, 0.4)
    e = PolarEstimate(1.0, 0.2, 0.05, 0.1, math.nan, 0.7, 0.4)  # a mean off the point
    b = to_base(mount, e)
    c, s = math.cos(0.4), math.sin(0.4)
    assert (b.x, b.y) == pytest.approx((0.15 + c * 0.7 - s * 0.4, -0.05 + s * 0.7 + c * 0.4))
    assert math.isnan(b.range_lower)


def test_the_lower_bound_stays_in_zero_to_the_range():
    mount = AntennaMount(x=-0.3)
    # 0.1 m ahead of an antenna 0.3 m behind the base: 0.2 m behind the base
    assert to_base(mount, _estimate(1.0, 0.0, lower=0.1)).range_lower == pytest.approx(0.2)
    # off the axis: the point at the lower bound along the bearing, from the base
    b = to_base(AntennaMount(x=0.2), _estimate(1.0, 0.6, lower=0.5))
    assert b.range_lower == pytest.approx(math.hypot(0.2 + 0.5 * math.cos(0.6),
                                                     0.5 * math.sin(0.6)))
    # behind the base the range shrinks; the bound never exceeds it
    b = to_base(AntennaMount(x=-0.3, yaw=math.pi), _estimate(0.5, 0.0, lower=0.5))
    assert b.range == pytest.approx(0.8) and b.range_lower <= b.range


@pytest.mark.parametrize('mount, r, bearing', [
    (AntennaMount(0.2, 0.0, 0.0), 1.0, 0.5),
    (AntennaMount(0.1, 0.15, -0.7), 2.0, -1.0),
    (AntennaMount(-0.17, 0.0, math.pi), 0.8, 2.5),
])
def test_the_stddevs_follow_a_sampled_transform(mount, r, bearing):
    # First order is what a small spread does: the sampled stddevs of the base's range and
    # bearing match the transformed ones.
    sr, sb = 0.01, 0.005
    rng = np.random.default_rng(3)
    rs = r + sr * rng.standard_normal(200_000)
    bs = bearing + sb * rng.standard_normal(200_000)
    c, s = math.cos(mount.yaw), math.sin(mount.yaw)
    ax, ay = rs * np.cos(bs), rs * np.sin(bs)
    x, y = mount.x + c * ax - s * ay, mount.y + s * ax + c * ay
    b = to_base(mount, _estimate(r, bearing, sr, sb))
    assert b.range_stddev == pytest.approx(np.std(np.hypot(x, y)), rel=0.02)
    assert b.bearing_stddev == pytest.approx(np.std(np.arctan2(y, x)), rel=0.02)
    assert b.range == pytest.approx(np.mean(np.hypot(x, y)), abs=1e-3)


def test_polar_covariance_is_range_along_and_arc_across():
    cov = polar_covariance(2.0, 0.0, 0.1, 0.05)
    assert cov == pytest.approx(np.diag([0.01, (2.0 * 0.05) ** 2]))
    turned = polar_covariance(2.0, math.pi / 2, 0.1, 0.05)
    assert turned == pytest.approx(np.diag([(2.0 * 0.05) ** 2, 0.01]), abs=1e-15)
    assert polar_stddevs(0.0, 2.0, turned) == pytest.approx((0.1, 0.05))


def test_at_the_origin_the_bearing_is_unknown():
    assert polar_stddevs(0.0, 0.0, np.diag([0.04, 0.01])) == pytest.approx((0.2, math.pi))


def test_in_a_fixed_frame_position_and_covariance_turn_with_the_base():
    # The base at (1, 2) facing +y: a tag 2 m ahead is at (1, 4); the range's spread is
    # along y there, the bearing's along x.
    e = _estimate(2.0, 0.0, 0.1, 0.05)
    x, y, cov = in_frame(Pose2D(1.0, 2.0, math.pi / 2), e)
    assert (x, y) == pytest.approx((1.0, 4.0))
    assert cov == pytest.approx(np.diag([(2.0 * 0.05) ** 2, 0.01]), abs=1e-15)
    assert rotate_covariance(cov, 0.0) == pytest.approx(cov)
    assert np.allclose(cov, cov.T)


def test_the_antenna_pose_composes_the_mount_on_the_base():
    mount = AntennaMount(0.2, 0.1, 0.5)
    p = mount.antenna_pose(Pose2D(1.0, -1.0, math.pi / 2))
    assert (p.x, p.y, p.yaw) == pytest.approx((0.9, -0.8, math.pi / 2 + 0.5))
    base = Pose2D(1.0, 2.0, 3.0)
    assert AntennaMount().antenna_pose(base) is base


def test_the_robot_file_geometry_defaults_and_values():
    assert robot_geometry({}) == RobotGeometry()
    g = robot_geometry({'footprint_radius': 0.17, 'antenna_x': 0.1, 'antenna_yaw': -0.2,
                        'dry_run': True})
    assert g.footprint_radius == 0.17 and g.antenna == AntennaMount(0.1, 0.0, -0.2)


@pytest.mark.parametrize('section, says', [
    ({'footprint_radius': -0.1}, 'footprint_radius must be >= 0'),
    ({'footprint_radius': math.nan}, 'footprint_radius must be finite'),
    ({'footprint_radius': '0.17'}, 'footprint_radius must be a real number'),
    ({'footprint_radius': True}, 'footprint_radius must be a real number'),
    ({'footprint_radius': 5.0}, 'footprint_radius must be <= 2'),
    ({'antenna_x': math.inf}, 'antenna_x must be finite'),
    ({'antenna_y': [0.1]}, 'antenna_y must be a real number'),
    ({'antenna_yaw': 4.0}, 'antenna_yaw must be <= 3.14159'),
])
def test_the_robot_file_geometry_refuses_with_the_key(section, says):
    with pytest.raises(ValueError) as err:
        robot_geometry(section)
    assert says in str(err.value)


def test_the_body_ahead_of_the_antenna_in_closed_form():
    r, cone = 0.17, math.pi / 4
    assert body_ahead_of_antenna(r, 0.0, half_angle=cone) == r  # at the centre: the radius
    assert body_ahead_of_antenna(r, r, half_angle=cone) == pytest.approx(r * (1 - 0.5 ** 0.5))
    assert body_ahead_of_antenna(r, r) == pytest.approx(r)       # a tag anywhere in front
    assert body_ahead_of_antenna(r, 0.3, half_angle=cone) == 0.0  # well beyond the edge
    assert body_ahead_of_antenna(r, 0.1, y=0.02, half_angle=cone) == r  # off the axis
    assert body_ahead_of_antenna(r, 0.1, yaw=0.2, half_angle=cone) == r
    assert body_ahead_of_antenna(0.0, 0.1) == 0.0                 # a point robot


@pytest.mark.parametrize('x', [0.0, 0.05, 0.12, 0.17, 0.25])
def test_no_body_point_is_nearer_a_tag_in_the_cone_than_the_bound(x):
    # Tags sampled within 45 deg of the boresight out to 3 m, body points over the disc: each
    # tag d from the antenna is at least d - body_ahead_of_antenna from every body point, and
    # far along the cone's edge the bound is met.
    rng = np.random.default_rng(5)
    r, cone = 0.17, math.pi / 4
    reach = body_ahead_of_antenna(r, x, half_angle=cone)
    d, phi = rng.uniform(0.0, 3.0, 4000), rng.uniform(-cone, cone, 4000)
    d[:20], phi[:20] = 3.0, cone
    tags = np.column_stack([x + d * np.cos(phi), d * np.sin(phi)])
    rho, psi = r * np.sqrt(rng.uniform(0, 1, 3000)), rng.uniform(-math.pi, math.pi, 3000)
    body = np.column_stack([rho * np.cos(psi), rho * np.sin(psi)])
    d_body = np.min(np.hypot(tags[:, None, 0] - body[None, :, 0],
                             tags[:, None, 1] - body[None, :, 1]), axis=1)
    assert np.all(d_body >= d - reach - 1e-9)
    if reach > 0.0:
        assert np.min(d_body - (d - reach)) < 0.01
