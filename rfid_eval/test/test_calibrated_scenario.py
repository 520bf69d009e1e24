"""Scenario.sensor: a calibration's model is the localizer's belief and the planner's edges."""

import math

import pytest

from rfid_core import guided_calibration as gc
from rfid_core.sensor_model import range_table_for_levels
from rfid_eval.evaluate import models_of, nominal_model, Scenario

PLAN = range_table_for_levels(8).plan
RANGES = (0.21, 0.3, 0.42, 0.6, 0.85, 1.15, 1.5, 1.95)


def _sensor():
    fit = gc.GuidedFit(PLAN.intensities_db, RANGES, tuple(0.05 * r for r in RANGES),
                       hpbw=math.radians(76.0), hpbw_stddev=0.03, fade_db=3.0,
                       fade_stddev_db=0.2, exponent=2.4, exponent_stddev=0.1,
                       front_to_back_db=17.0, p_miss=0.03, p_false=0.001, angles=PLAN.angles)
    return tuple((k, tuple(v) if isinstance(v, list) else v)
                 for k, v in gc.range_table_params(fit).items())


def test_a_calibrated_scenario_believes_and_plans_with_the_calibration():
    s = Scenario(truth='physical-typical', sensor=_sensor())
    _, belief = models_of(s)
    assert belief.to_params()['ranges'] == pytest.approx(RANGES)
    assert belief.to_params()['beam_half_width'] == pytest.approx(math.radians(38.0), abs=1e-4)
    assert belief.p_false == pytest.approx(Scenario().belief_p_false)
    assert s.planner_settings().mpc.probe_edges == pytest.approx(RANGES)
    # without one, the shipped model
    assert nominal_model(Scenario()).to_params()['ranges'] != pytest.approx(RANGES)
