import pytest

from rfid_bringup.system import sim_system


def test_the_paper_reader_goes_to_reader_localizer_and_planner():
    specs = {s.name: s for s in sim_system(reader='paper')}
    assert specs['rfid_reader'].parameters['sensor.reader'] == 'paper'
    assert specs['rfid_localizer'].parameters['sensor.reader'] == 'paper'
    assert specs['rfid_planner'].parameters['sensor.reader'] == 'paper'
    # the preset's own four levels, whatever sensor.levels says
    from rfid_ros.sensor_params import sensor_model_from, SENSOR_PARAMS
    for n in ('rfid_reader', 'rfid_localizer', 'rfid_planner'):
        values = {**{p.name: p.default for p in SENSOR_PARAMS}, **specs[n].parameters}
        assert values['sensor.levels'] == 8
        assert sensor_model_from(values).plan.intensities_db == (3.0, 6.0, 9.0, 12.0)
    # the planner's probe edges are that reader's read ranges straight ahead
    from rfid_core.equivalent_models import nominal_read_ranges
    from rfid_core.readers import reader_model
    ahead = nominal_read_ranges(reader_model('paper'))[:, 1]
    assert ahead == pytest.approx([0.1, 0.5, 2.0, 4.0])


def test_the_default_reader_leaves_the_yaml_alone():
    for s in sim_system():
        assert 'sensor.reader' not in s.parameters and 'probe_edges' not in s.parameters


def test_an_unknown_reader_is_refused():
    with pytest.raises(ValueError, match='reader'):
        sim_system(reader='nope')
