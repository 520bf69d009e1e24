"""Tests of the drive geometry against the kinematics and dense sampling of the drive."""

from __future__ import annotations

import numpy as np

from rfid_core.kinematics import polar_to_xy, relative_after
from rfid_mpc_planner.geometry import band_edges, closest_approach, entry_distance, tangents, track

RNG = np.random.default_rng(5)
R = RNG.uniform(0.2, 4.0, 400)
B = RNG.uniform(-np.pi, np.pi, 400)


def _sampled_closest(r, rel, d, points=4001):
    s = np.linspace(0.0, d, points)
    x, y = polar_to_xy(r, rel)
    return float(np.min(np.hypot(x - s, y)))


def test_band_edges_end_the_drive_on_the_circle():
    d = RNG.uniform(0.05, 3.0, R.size)
    rho = RNG.uniform(0.0, 1.0, R.size)
    lo, hi = band_edges(R, B, d, rho)
    reachable = (np.abs(R - d) <= rho) & (rho <= R + d)
    assert 50 < reachable.sum() < R.size   # both kinds of case are exercised
    for heading in (lo, hi):
        r_end, _ = relative_after(R, B, heading, d)
        assert np.allclose(r_end[reachable], rho[reachable], atol=1e-9)
    # Out of reach: aim at the target.
    assert np.array_equal(lo[~reachable], B[~reachable])
    assert np.array_equal(hi[~reachable], B[~reachable])


def test_band_edges_are_finite_for_degenerate_drives():
    lo, hi = band_edges(np.array([0.0, 1.0]), np.array([0.3, -0.2]), 0.0, 0.5)
    assert np.array_equal(lo, [0.3, -0.2]) and np.array_equal(hi, [0.3, -0.2])


def test_tangents_graze_the_circle():
    rho = 0.15
    lo, hi = tangents(R, B, rho)
    outside = R > rho
    for heading in (lo, hi):
        along, cross2 = track(R, B - heading)
        assert np.allclose(np.sqrt(cross2[outside]), rho, atol=1e-12)
        assert np.all(along[outside] > 0.0)   # the tangent point lies ahead
    assert np.array_equal(lo[~outside], B[~outside])


def test_entry_distance_ends_on_the_circle_where_the_line_meets_it():
    rel = RNG.uniform(-1.5, 1.5, R.size)
    rho = 0.3
    along, cross2 = track(R, rel)
    d = entry_distance(along, cross2, rho)
    meets = (cross2 <= rho * rho) & (R > rho)
    assert meets.sum() > 20
    r_end, _ = relative_after(R[meets], rel[meets], 0.0, d[meets])
    assert np.allclose(r_end, rho, atol=1e-9)
    # Where the line misses the circle: the closest point of the line.
    miss = cross2 > rho * rho
    assert np.allclose(d[miss], along[miss])


def test_closest_approach_matches_a_sampled_drive():
    rel = RNG.uniform(-np.pi, np.pi, 200)
    d = RNG.uniform(0.0, 5.0, 200)
    r_end, _ = relative_after(R[:200], rel, 0.0, d)
    got = closest_approach(R[:200], rel, d, r_end)
    want = [_sampled_closest(r, a, dd) for r, a, dd in zip(R[:200], rel, d, strict=True)]
    assert np.allclose(got, want, atol=5e-3)
    assert np.all(got <= np.asarray(want) + 1e-12)   # never more optimistic than sampling
