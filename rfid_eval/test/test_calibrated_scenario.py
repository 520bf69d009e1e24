"""Scenario.sensor: a calibration's model is the localizer's belief and the planner's edges."""

from dataclasses import replace
import math

import pytest

from rfid_core import guided_calibration as gc
from rfid_core.sensor_model import range_table_for_levels
from rfid_eval.evaluate import calibrated, models_of, nominal_model, Scenario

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


def test_a_calibrated_scenario_takes_what_the_file_gives_each_node():
    fit = gc.GuidedFit(PLAN.intensities_db, RANGES, tuple(0.05 * r for r in RANGES),
                       hpbw=math.radians(76.0), hpbw_stddev=0.03, fade_db=3.0,
                       fade_stddev_db=0.2, exponent=2.4, exponent_stddev=0.1,
                       front_to_back_db=17.0, p_miss=0.03, p_false=0.001, angles=PLAN.angles,
                       rssi_offset_db=-57.0, rssi_offset_stddev_db=0.4,
                       rssi_slope_db_per_decade=40.0, rssi_ceiling_dbm=-31.0)
    params = gc.node_parameters(fit)
    local = params[gc.LOCALIZER]
    s = calibrated(Scenario(truth='physical-typical'), params)
    assert s.planner_settings().mpc.probe_edges == pytest.approx(RANGES)
    assert s.belief_rssi_offset_db == local['fusion.rssi_offset_db']
    assert s.rssi_offset_sigma_db == local['fusion.rssi_offset_sigma_db'] == 1.0
    assert s.rssi_ceiling_dbm == -31.5
    # a robot file's own prior beside the calibration wins
    assert calibrated(Scenario(), params, rssi_offset_sigma_db=2.0).rssi_offset_sigma_db == 2.0
    # a file without an RSSI fit or a ceiling leaves the scenario's own
    bare = calibrated(Scenario(rssi_ceiling_dbm=-20.0), gc.node_parameters(
        replace(fit, rssi_offset_db=math.nan, rssi_ceiling_dbm=math.nan)))
    assert bare.rssi_ceiling_dbm == -20.0
    assert bare.belief_rssi_offset_db == Scenario().belief_rssi_offset_db
    assert bare.rssi_offset_sigma_db == Scenario().rssi_offset_sigma_db
