"""The model's own range error is added to every fused estimate's stddev, in quadrature."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import BELIEF_RADIUS, link_budget_for_levels
from rfid_localizer.estimators import make_estimator
from rfid_localizer.fusion import FusionConfig

MODEL = link_budget_for_levels(8, p_false=0.01)


@pytest.mark.parametrize('method', ['fused', 'adaptive'])
def test_the_stddev_is_the_beliefs_and_the_models_in_quadrature(method):
    code = MODEL.expected_code(np.array(0.6), np.array(0.1))
    plain = make_estimator(method, MODEL, radius=BELIEF_RADIUS, use_rssi=False)
    wide = make_estimator(method, MODEL, radius=BELIEF_RADIUS, use_rssi=False,
                          range_sd_share=0.25)
    a, b = plain.update(code, Pose2D()), wide.update(code, Pose2D())
    assert (a.range, a.bearing, a.range_lower) == (b.range, b.bearing, b.range_lower)
    assert b.range_stddev == pytest.approx(math.hypot(a.range_stddev, 0.25 * a.range))
    assert b.bearing_stddev == a.bearing_stddev


def test_a_share_out_of_range_is_refused():
    for bad in (-0.1, 1.5, math.nan):
        with pytest.raises(ValueError, match='range_sd_share'):
            FusionConfig(range_sd_share=bad)
