"""Arrival on evidence: the reader's range scale in the arrival rule, the probes and the pace."""

from __future__ import annotations

from dataclasses import replace
import math
from types import SimpleNamespace

import pytest

from rfid_mpc_planner.approach import (
    Approach,
    ApproachSettings,
    believed_edges,
    effective_stddev,
    known_scale,
    PlannerEstimate,
)
from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.mpc import probe_distance

ACTIVE = MpcConfig(mode='active')
SETTINGS = ApproachSettings()
# The rule of the paper's modes, which active mode used too before it knew of the scale.
PLAIN = replace(SETTINGS, active_arrival_confidence=SETTINGS.arrival_confidence)


def _estimate(r, b=0.0, sr=0.0, sb=0.0, scale=math.nan, scale_sd=math.nan):
    return PlannerEstimate(True, r, b, sr, sb, range_scale=scale, range_scale_stddev=scale_sd)


def _decide(estimate, config=ACTIVE, settings=SETTINGS):
    return Approach().decide(estimate, config, settings)


def test_a_reader_whose_scale_is_unsure_does_not_arrive_on_the_range_alone():
    # The localizer has seen the reader reach 20 % further than the model, give or take 5 %:
    # 0.26 m is then 0.06 m off by one stddev (5 % of the 1.2 m innermost read range).
    est = _estimate(0.26, sr=0.02, scale=1.2, scale_sd=0.05)
    sure = replace(SETTINGS, active_arrival_confidence=1.0)
    # The range alone (no scale term) says arrived at the same confidence.
    assert _decide(_estimate(0.26, sr=0.02), settings=sure).success
    d = _decide(est, settings=sure)
    assert not d.stop, 'with the scale uncertainty it is not sure yet'
    assert d.plan.headings[0] == pytest.approx(0.0) and d.plan.distances[0] > 0.0
    # Once the scale is pinned down the same estimate arrives.
    assert _decide(_estimate(0.26, sr=0.02, scale=1.2, scale_sd=0.0), settings=sure).success


def test_without_a_learnt_scale_the_assumed_scale_stddev_counts():
    est = _estimate(0.26, sr=0.02)
    assert _decide(est).success   # scale_stddev 0: the model is trusted
    sure = replace(SETTINGS, active_arrival_confidence=1.0)
    assert _decide(est, settings=sure).success
    assert not _decide(est, settings=replace(sure, scale_stddev=0.05)).stop


def test_the_scale_term_grows_with_the_range_beyond_the_innermost_edge():
    s = replace(SETTINGS, scale_stddev=0.1)
    assert effective_stddev(_estimate(0.5, sr=0.0), ACTIVE, s) == pytest.approx(0.1)
    assert effective_stddev(_estimate(3.0, sr=0.0), ACTIVE, s) == pytest.approx(0.3)
    assert effective_stddev(_estimate(3.0, sr=0.4), ACTIVE, s) == pytest.approx(0.5)
    # A learnt stddev replaces the assumed one.
    assert effective_stddev(_estimate(3.0, sr=0.4, scale=1.0, scale_sd=0.0), ACTIVE, s) == 0.4


@pytest.mark.parametrize('mode', ['paper', 'free', 'robust'])
def test_the_other_modes_ignore_the_scale(mode):
    config = MpcConfig(mode=mode)
    settings = replace(SETTINGS, scale_stddev=0.2)
    for r, sr in ((0.22, 0.06), (0.6, 0.2), (2.5, 0.3)):
        plain = Approach().decide(PlannerEstimate(True, r, 0.1, sr, 0.1), config, SETTINGS)
        scaled = Approach().decide(_estimate(r, 0.1, sr, 0.1, 1.3, 0.2), config, settings)
        assert scaled == plain


@pytest.mark.parametrize('scale, sd, expected', [
    (1.2, 0.05, (1.2, 0.05)), (math.nan, math.nan, (1.0, math.nan)),
    (0.0, 0.0, (1.0, math.nan)), (-1.0, 0.1, (1.0, math.nan)), (math.inf, 0.1, (1.0, math.nan)),
    (50.0, 0.1, (1.0, math.nan)), (1.2, -0.1, (1.2, math.nan)), (1.2, math.inf, (1.2, math.nan)),
    (True, 0.1, (1.0, math.nan)), ('1.2', 0.1, (1.0, math.nan)),
])
def test_only_a_sound_scale_is_believed(scale, sd, expected):
    got = known_scale(_estimate(1.0, scale=scale, scale_sd=sd))
    assert got[0] == expected[0]
    assert got[1] == expected[1] or (math.isnan(got[1]) and math.isnan(expected[1]))


def test_probes_put_the_believed_read_ranges_on_the_tag():
    scaled = believed_edges(ACTIVE, 1.5)
    assert scaled.probe_edges == pytest.approx((1.5, 3.0, 4.5, 6.0))
    # Nominal edges: the 2 m edge is the longest probe (1.5 m); believed ones: 3 m (0.5 m),
    # the 1.5 m one being the innermost, which waits for a sharper estimate.
    assert probe_distance(3.5, 0.3, ACTIVE) == pytest.approx(1.5)
    assert probe_distance(3.5, 0.3, scaled) == pytest.approx(0.5)
    d = _decide(_estimate(3.5, sr=0.3, scale=1.5, scale_sd=0.0))
    assert not d.clamped and d.plan.distances[0] == pytest.approx(0.5)
    nominal = _decide(_estimate(3.5, sr=0.3))
    assert nominal.plan.distances[0] == pytest.approx(1.5)


def test_edges_the_config_cannot_hold_stay_nominal():
    assert believed_edges(ACTIVE, 1.0) is ACTIVE
    assert believed_edges(ACTIVE, 30.0).probe_edges == ACTIVE.probe_edges  # 120 m > 100


def test_the_estimate_takes_the_scale_where_its_source_has_one():
    old = SimpleNamespace(found=True, range=1.0, bearing=0.1, range_stddev=0.2,
                          bearing_stddev=0.1, range_lower=0.5)
    e = PlannerEstimate.of(old)
    assert math.isnan(e.range_scale) and math.isnan(e.range_scale_stddev)
    new = SimpleNamespace(**vars(old), range_scale=1.1, range_scale_stddev=0.05)
    assert PlannerEstimate.of(new).range_scale == 1.1
    assert PlannerEstimate.of(new).range_scale_stddev == 0.05


@pytest.mark.parametrize('field', ['active_arrival_confidence', 'scale_stddev'])
@pytest.mark.parametrize('bad', [-0.1, math.nan, math.inf, True, '1', 20.0])
def test_the_new_settings_are_validated(field, bad):
    with pytest.raises(ValueError, match=field):
        ApproachSettings(**{field: bad})
