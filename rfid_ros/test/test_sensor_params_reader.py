import pytest

from rfid_core.readers import reader_model
from rfid_core.sensor_model import DEFAULT_LEVELS, range_table_for_levels
from rfid_ros.sensor_params import check_sensor, READER, sensor_model_from, SENSOR_PARAMS


def _defaults():
    return {p.name: p.default for p in SENSOR_PARAMS}


def test_no_preset_keeps_the_sensor_values():
    v = _defaults()
    assert v[READER] == ''
    assert sensor_model_from(v).to_params() == range_table_for_levels(DEFAULT_LEVELS).to_params()
    v['sensor.levels'] = 0
    assert sensor_model_from(v).to_params() == reader_model().to_params()
    v['sensor.ranges'] = (0.5, 1.0, 1.5, 2.0)
    assert sensor_model_from(v).ranges == (0.5, 1.0, 1.5, 2.0)


def test_a_preset_replaces_the_shape_and_keeps_the_read_errors():
    v = _defaults()
    v.update({READER: 'paper', 'sensor.ranges': (0.5, 1.0, 1.5, 2.0), 'sensor.p_miss': 0.05,
              'sensor.edge_width': 0.02})
    m = sensor_model_from(v)
    assert m.to_params() == reader_model('paper', p_miss=0.05, edge_width=0.02).to_params()
    assert check_sensor(v) is None


def test_an_unknown_preset_is_refused_with_the_reason():
    spec = next(p for p in SENSOR_PARAMS if p.name == READER)
    assert 'paper' in spec.choices and '' in spec.choices
    v = _defaults()
    v[READER] = 'nope'
    assert 'reader must be one of' in check_sensor(v)
    with pytest.raises(ValueError):
        sensor_model_from(v)
