"""sensor.levels: one parameter picks the scan plan's levels and the table's read ranges."""

from __future__ import annotations

import pytest

from rfid_core.sensor_model import DEFAULT_LEVELS, level_set, LinkBudgetModel
from rfid_ros.sensor_params import check_sensor, sensor_model_from, SENSOR_PARAMS

DEFAULTS = {p.name: p.default for p in SENSOR_PARAMS}


def test_the_default_is_the_default_level_set():
    assert DEFAULTS['sensor.levels'] == DEFAULT_LEVELS
    model = sensor_model_from(DEFAULTS)
    assert (model.plan.intensities_db, model.ranges) == level_set(DEFAULT_LEVELS)


def test_zero_levels_keep_the_lists_as_given():
    model = sensor_model_from({**DEFAULTS, 'sensor.levels': 0})
    assert model.plan.intensities_db == (3.0, 6.0, 9.0, 12.0)
    assert model.ranges == (1.0, 2.0, 3.0, 4.0)


@pytest.mark.parametrize('n', [4, 6, 8])
def test_a_level_count_replaces_intensities_and_ranges(n):
    model = sensor_model_from({**DEFAULTS, 'sensor.levels': n,
                               'sensor.intensities_db': [1.0, 2.0, 4.0, 5.0]})
    assert model.plan.intensities_db == level_set(n)[0]
    assert model.ranges == level_set(n)[1]


def test_a_link_budget_takes_the_intensities_only():
    model = sensor_model_from({**DEFAULTS, 'sensor.model': 'link_budget', 'sensor.levels': 6})
    assert isinstance(model, LinkBudgetModel)
    assert model.plan.intensities_db == level_set(6)[0]
    # its read ranges come from its own budget: the lowest level reads closest
    assert model.read_range(level_set(6)[0][0]) < model.read_range(3.0)


@pytest.mark.parametrize('bad', [1, 3, -2, True, 2.5])
def test_bad_level_counts_are_refused_with_a_reason(bad):
    reason = check_sensor({**DEFAULTS, 'sensor.levels': bad})
    assert reason is not None and 'levels' in reason


def test_negative_relative_intensities_are_declared():
    spec = next(p for p in SENSOR_PARAMS if p.name == 'sensor.intensities_db')
    assert spec.min <= level_set(8)[0][0]


def test_a_reader_preset_brings_its_own_levels_whatever_sensor_levels_says():
    from rfid_core.readers import reader_model
    for levels in (0, 4, 8):
        model = sensor_model_from({**DEFAULTS, 'sensor.reader': 'paper', 'sensor.levels': levels})
        assert model.to_params() == reader_model('paper').to_params()


def test_the_lists_a_level_set_replaces_are_still_checked():
    reason = check_sensor({**DEFAULTS, 'sensor.ranges': [4.0, 3.0, 2.0, 1.0]})
    assert DEFAULTS['sensor.levels'] and reason is not None and 'ranges' in reason
