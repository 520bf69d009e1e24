"""Tests of the robust mode: safe first windows under an uncertain estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.kinematics import polar_to_xy, relative_after
from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.mpc import plan
from rfid_mpc_planner.robust import safe_distance, scenarios

PAPER_07 = MpcConfig(mode='paper', alpha=0.7)
# Scenarios reach 2 sd, and every case below puts the truth within 2 sd of the estimate.
ROBUST = MpcConfig(mode='robust', scenario_sigma=2.0)


def _violates(true_r: float, true_b: float, heading: float, distance: float,
              min_distance: float) -> bool:
    """Did the first window pass the true tag or come closer than min_distance to it?"""
    s = np.linspace(0.0, distance, 2001)
    x, y = polar_to_xy(true_r, true_b - heading)
    closest = float(np.min(np.hypot(x - s, y)))
    r1, b1 = relative_after(true_r, true_b, heading, distance)
    return closest < min_distance or abs(float(b1)) > math.pi / 2.0


# (estimate r, estimate b, range sd, bearing sd, true r, true b): the truth is within 2 sd.
CASES = [
    (1.0, 0.0, 0.2, 0.0, 0.62, 0.0),       # tag nearer than estimated: alpha 0.7 hits it
    (1.0, 0.0, 0.0, 0.5, 1.0, 0.95),       # bearing off: alpha 0.7 drives past it
    (1.5, 0.3, 0.3, 0.25, 0.95, 0.75),     # both
    (0.8, -1.0, 0.15, 0.3, 0.52, -1.55),
]


@pytest.mark.parametrize('est_r, est_b, sr, sb, true_r, true_b', CASES)
def test_alpha_07_overshoots_where_robust_does_not(est_r, est_b, sr, sb, true_r, true_b):
    md = ROBUST.min_distance
    aggressive = plan(est_r, est_b, PAPER_07)
    assert _violates(true_r, true_b, aggressive.headings[0], aggressive.distances[0], md)
    safe = plan(est_r, est_b, ROBUST, sr, sb)
    assert safe.distances[0] > 0.0   # it still makes progress
    assert not _violates(true_r, true_b, safe.headings[0], safe.distances[0], md * 0.999)


def test_sharp_estimate_drives_at_least_as_far_as_alpha_07():
    for r, b in [(1.0, 0.0), (1.9, 0.7), (2.5, -2.0)]:
        fast = plan(r, b, PAPER_07)
        sharp = plan(r, b, ROBUST, 0.0, 0.0)
        assert sharp.distances[0] >= fast.distances[0] - 1e-12
        assert sharp.distances[0] <= ROBUST.max_distance + 1e-12


def test_first_window_shrinks_as_the_estimate_gets_vaguer():
    lengths = [plan(2.0, 0.2, ROBUST, sd, sd / 2.0).distances[0] for sd in (0.0, 0.1, 0.3, 0.6)]
    assert all(a >= b for a, b in zip(lengths, lengths[1:], strict=False))
    assert lengths[0] > lengths[-1]


def test_hopeless_estimate_only_turns():
    result = plan(1.0, 0.5, ROBUST, 0.7, 0.0)   # the tag may be right here
    assert result.distances[0] == 0.0
    assert all(math.isfinite(v) for v in result.headings + result.distances)


def test_scenarios_are_the_sigma_points():
    rs, bs = scenarios(1.0, 0.1, 0.2, 0.05, 2.0)
    assert len(rs) == 9
    assert set(np.round(rs, 12)) == {0.6, 1.0, 1.4}
    assert set(np.round(bs, 12)) == {0.0, 0.1, 0.2}
    rs, _ = scenarios(0.5, 0.0, 1.0, 0.0, 2.0)
    assert np.min(rs) == 0.0


def test_safe_distance_is_safe_and_tight():
    rng = np.random.default_rng(11)
    for _ in range(50):
        rs = rng.uniform(0.3, 3.0, 9)
        bs = rng.uniform(-1.2, 1.2, 9)
        heading = float(rng.uniform(-0.5, 0.5))
        md = float(rng.uniform(0.0, 0.2))
        d = safe_distance(rs, bs, heading, md)
        if d <= 0.0:
            continue
        pairs = list(zip(rs, bs, strict=True))
        assert not any(_violates(r, b, heading, d, md * 0.999) for r, b in pairs)
        assert any(_violates(r, b, heading, d + 1e-2, md) for r, b in pairs)


def test_closed_loop_with_a_bounded_estimate_error():
    """The estimate is off by l = 0.25 m (the paper's N_l), in a direction that changes."""
    error = 0.25

    def run(config: MpcConfig, uncertain: bool) -> tuple[int, bool]:
        x, y, yaw = 0.0, 0.0, 0.0
        tag = (1.5, 1.2)
        for k in range(30):
            dx, dy = tag[0] - x, tag[1] - y
            true_r = math.hypot(dx, dy)
            true_b = math.atan2(dy, dx) - yaw
            if true_r < config.eps:
                return k, False
            ex, ey = polar_to_xy(true_r, true_b)
            ex, ey = ex + error * math.cos(2.5 + 2.0 * k), ey + error * math.sin(2.5 + 2.0 * k)
            est_r, est_b = math.hypot(ex, ey), math.atan2(ey, ex)
            # Two standard deviations cover the error disc.
            sr = error / 2.0 if uncertain else 0.0
            sb = math.asin(min(1.0, error / est_r)) / 2.0 if uncertain else 0.0
            step = plan(est_r, est_b, config, sr, sb)
            h, d = step.headings[0], step.distances[0]
            if _violates(true_r, true_b, h, d, 0.05):
                return k, True
            yaw += h
            x, y = x + d * math.cos(yaw), y + d * math.sin(yaw)
        return 30, False

    robust_windows, robust_bad = run(ROBUST, True)
    slow_windows, slow_bad = run(MpcConfig(mode='paper', alpha=0.3), False)
    fast_windows, fast_bad = run(PAPER_07, False)
    assert fast_bad and not robust_bad and not slow_bad
    assert robust_windows <= fast_windows < slow_windows
