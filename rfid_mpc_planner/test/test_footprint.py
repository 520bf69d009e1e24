"""A robot with a body: eps, the stand-off and the clearance from its footprint's edge, and no
plan that brings the footprint within the collision distance of the tag."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rfid_mpc_planner.approach import (
    Approach,
    ApproachSettings,
    check_stop_radius,
    PlannerEstimate,
)
from rfid_mpc_planner.config import about_centre, MODES, MpcConfig

COLLISION = 0.05  # the evaluator's: closer than this to the tag is a hit


def _closest_edge(r: float, bearing: float, heading: float, distance: float,
                  radius: float) -> float:
    """The footprint edge's closest distance to a tag at (r, bearing) over a turn in place by
    ``heading`` then a straight drive of ``distance``."""
    tx, ty = r * math.cos(bearing), r * math.sin(bearing)
    ux, uy = math.cos(heading), math.sin(heading)
    along = min(max(tx * ux + ty * uy, 0.0), distance)
    return math.hypot(tx - along * ux, ty - along * uy) - radius


def test_without_a_footprint_the_config_is_the_same():
    config = MpcConfig()
    assert about_centre(config) is config
    assert about_centre(config, 0.5) == MpcConfig(eps=0.5)


def test_the_radii_grow_by_the_footprint():
    centre = about_centre(MpcConfig(footprint_radius=0.17), 0.4)
    assert (centre.eps, centre.standoff, centre.min_distance, centre.footprint_radius) == \
        pytest.approx((0.57, 0.32, 0.27, 0.0))


def test_a_stop_radius_beyond_reach_is_refused():
    with pytest.raises(ValueError, match='eps \\+ footprint_radius'):
        MpcConfig(eps=9.5, footprint_radius=1.0)
    assert check_stop_radius(9.5, MpcConfig(footprint_radius=1.0)) is not None
    assert check_stop_radius(9.0, MpcConfig(footprint_radius=1.0)) is None


@pytest.mark.parametrize('radius, arrived', [(0.0, False), (0.17, True)])
def test_eps_is_measured_from_the_footprints_edge(radius, arrived):
    # The tag 0.4 m from the base's centre: 0.23 m from the edge of a 0.17 m footprint,
    # inside eps 0.3; a point robot is still 0.4 m away.
    d = Approach().decide(PlannerEstimate(True, 0.4, 0.0, 0.0, 0.0, 0.4),
                          MpcConfig(footprint_radius=radius), ApproachSettings())
    assert d.stop is arrived


@pytest.mark.parametrize('mode', MODES)
@pytest.mark.parametrize('radius', [0.17, 0.3])
def test_no_plan_brings_the_footprint_within_the_collision_distance(mode, radius):
    # A grid of estimates, the tag where each says: wherever it is, whichever way, however
    # sure, the first window never takes the footprint's edge within COLLISION of it.
    config = MpcConfig(mode=mode, footprint_radius=radius)
    settings = ApproachSettings()
    worst = math.inf
    moves = 0
    for r, b, sr in itertools.product(np.linspace(radius + 0.05, 3.0, 8),
                                      np.linspace(-math.pi, math.pi, 7),
                                      (0.0, 0.05, 0.3)):
        for lower in (math.nan, max(0.0, r - 2 * sr)):
            estimate = PlannerEstimate(True, float(r), float(b), sr, 0.05, lower)
            d = Approach().decide(estimate, config, settings)
            if d.stop:
                continue
            moves += 1
            worst = min(worst, _closest_edge(r, b, d.plan.headings[0], d.plan.distances[0],
                                             radius))
    assert moves > 100
    assert worst >= COLLISION


def test_a_point_robots_plans_would_hit_a_body():
    # Why the footprint is needed: planned for a point, a 0.17 m robot's edge reaches the tag.
    config = MpcConfig()
    d = Approach().decide(PlannerEstimate(True, 0.5, 0.0, 0.0, 0.0, 0.5), config,
                          ApproachSettings())
    assert not d.stop
    assert _closest_edge(0.5, 0.0, d.plan.headings[0], d.plan.distances[0], 0.17) < COLLISION
