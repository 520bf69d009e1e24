"""The default belief's link budget against closed forms: read ranges that follow the power,
a beam that narrows the reach off boresight, and an edge as wide as the fade it stands for."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.sensor_model import (
    BELIEF_FADE_DB,
    level_intensities,
    link_budget_for_levels,
    link_budget_ranges,
    read_range_for,
    softness_for_fade,
)


@pytest.mark.parametrize('levels', [4, 6, 8])
def test_boresight_ranges_follow_the_power(levels):
    model = link_budget_for_levels(levels)
    intensities = level_intensities(levels)
    want = [10.0 ** ((i - 3.0) / 20.0) for i in intensities]
    assert link_budget_ranges(intensities) == pytest.approx(want, abs=1e-4)
    got = [model.read_range(i) for i in intensities]
    assert got == pytest.approx(want, rel=1e-4)
    # x sqrt 2 per 3 dB (3 dB is a factor 2 to within 0.2 %): 1.41 / 2 / 2.83 m where the
    # paper's table has 2 / 3 / 4 m
    assert got[-3:] == pytest.approx([math.sqrt(2.0), 2.0, 2.0 * math.sqrt(2.0)], rel=5e-3)
    # below 3 dB the levels' rule already is the power law
    for i, r in zip(intensities, got, strict=True):
        if i <= 3.0:
            assert r == pytest.approx(read_range_for(i), rel=1e-4)


def test_the_reach_shrinks_off_boresight_as_the_pattern_says():
    model = link_budget_for_levels(8)
    phi = math.radians(45.0)
    drop_db = 12.0 * (phi / model.beamwidth) ** 2  # the parabolic main lobe
    for i in model.plan.intensities_db:
        assert model.read_range(i, phi) == pytest.approx(
            model.read_range(i) * 10.0 ** (-drop_db / 20.0), rel=1e-9)
    # P(found) is one half on that edge, for the middle antenna's beam turned by 45 deg
    r = model.read_range(model.plan.intensities_db[-1], phi)
    p = model.p_found(np.array(r * math.cos(phi)), np.array(r * math.sin(phi)))
    assert p[-1, 1] == pytest.approx(0.5, abs=1e-6)


@pytest.mark.parametrize('fade', [1.0, BELIEF_FADE_DB, 5.5])
def test_the_edge_is_as_wide_as_the_fade(fade):
    # P(found) against the margin is the CDF of the fade that closes the link: its stddev,
    # by quadrature of the density, is the fade's
    s = softness_for_fade(fade)
    m = np.linspace(-60.0 * s, 60.0 * s, 200_001)
    cdf = 0.5 * (1.0 + np.tanh(0.5 * m / s))
    pdf = np.gradient(cdf, m)
    var = np.trapezoid(m * m * pdf, m)
    assert math.sqrt(var) == pytest.approx(fade, rel=1e-4)
    model = link_budget_for_levels(8, fade)
    assert model.softness_db == pytest.approx(s)


def test_bad_fades_are_refused():
    for bad in (0.0, -1.0, math.inf):
        with pytest.raises(ValueError):
            softness_for_fade(bad)
