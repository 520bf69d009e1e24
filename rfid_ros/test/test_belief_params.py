"""The link-budget belief of docs/belief.md as a localizer's sensor.* values."""

from __future__ import annotations

from rfid_core.sensor_model import link_budget_for_levels
from rfid_ros.sensor_params import BELIEF_SENSOR_PARAMS, sensor_model_from


def test_the_documented_values_build_the_link_budget_belief():
    values = {p.name: p.default for p in BELIEF_SENSOR_PARAMS}
    values.update({'sensor.model': 'link_budget', 'sensor.offset_dbm': 2.6762,
                   'sensor.beamwidth': 1.2217304763960306, 'sensor.front_to_back_db': 15.0,
                   'sensor.softness_db': 1.6539866862653763})
    want = link_budget_for_levels(values['sensor.levels'], p_false=values['sensor.p_false'])
    assert sensor_model_from(values).to_params() == want.to_params()
