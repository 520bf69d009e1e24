"""The robot file's calibration_file: one guided calibration that the reader, the localizer
and the planner all take, refused with the reason when it is not one."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from rfid_bringup.system import hardware_system
from rfid_core import guided_calibration as gc
from rfid_core.sensor_model import range_table_for_levels

TEMPLATE = Path(__file__).resolve().parents[1] / 'config' / 'robot.yaml'
PLAN = range_table_for_levels(8).plan
RANGES = (0.21, 0.3, 0.42, 0.6, 0.85, 1.15, 1.5, 1.95)


def _calibration(path: Path) -> gc.GuidedFit:
    fit = gc.GuidedFit(PLAN.intensities_db, RANGES, tuple(0.05 * r for r in RANGES),
                       hpbw=math.radians(76.0), hpbw_stddev=0.03, fade_db=3.2,
                       fade_stddev_db=0.2, exponent=2.4, exponent_stddev=0.1,
                       front_to_back_db=17.0, p_miss=0.03, p_false=0.001,
                       rssi_offset_db=-57.0, rssi_offset_stddev_db=0.8,
                       rssi_slope_db_per_decade=47.0, rssi_slope_stddev_db=3.0,
                       rssi_residual_db=5.0, n_reads=3840, n_rssi_reads=900,
                       angles=PLAN.angles)
    gc.write_calibration(path, fit)
    return fit


def _robot_file(tmp_path: Path, calibration: str, **sections) -> str:
    data = yaml.safe_load(TEMPLATE.read_text())
    data['robot']['calibration_file'] = calibration
    for name, params in sections.items():
        data[name]['ros__parameters'].update(params)
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_every_node_takes_the_calibration(tmp_path):
    from rfid_localizer.localizer_node import build_pipeline
    from rfid_localizer.localizer_node import PARAMS as LOCALIZER
    from rfid_mpc_planner.planner_node import PARAMS as PLANNER
    from rfid_mpc_planner.planner_node import planner_settings
    from rfid_reader_driver.reader_node import check_params
    from rfid_reader_driver.reader_node import PARAMS as READER
    fit = _calibration(tmp_path / 'cal.yaml')
    specs = {s.name: s for s in hardware_system(_robot_file(tmp_path, 'cal.yaml'))}

    def values(table, name):
        out = {p.name: p.default for p in table}
        given = specs[name].parameters
        unknown = sorted(set(given) - set(out) - {'use_sim_time'})
        assert not unknown, unknown
        out.update(given)
        return out

    reader = values(READER, 'rfid_reader')
    assert check_params(reader) is None
    assert reader['sensor.ranges'] == list(RANGES)
    local = build_pipeline(values(LOCALIZER, 'rfid_localizer'))
    assert local.model.to_params()['ranges'] == pytest.approx(RANGES)
    assert local.model.to_params()['beam_half_width'] == pytest.approx(0.5 * fit.hpbw,
                                                                      abs=1e-4)
    assert local.model.plan == PLAN
    offset = specs['rfid_localizer'].parameters['fusion.rssi_offset_db']
    assert offset == pytest.approx(gc.belief_rssi_offset(fit, gc.range_table_params(fit)),
                                   abs=1e-3)
    # the template's own choice of how far to learn the offset stays
    assert specs['rfid_localizer'].parameters['fusion.rssi_offset_sigma_db'] == 6.0
    planner = planner_settings(values(PLANNER, 'rfid_planner'))
    assert planner.mpc.probe_edges == pytest.approx(RANGES)
    assert not any(k.startswith(('sensor.', 'fusion.'))
                   for k in specs['motion_executor'].parameters)


def test_without_a_calibration_the_nodes_keep_their_model():
    specs = {s.name: s for s in hardware_system(str(TEMPLATE))}
    assert not any(k.startswith('sensor.') for s in specs.values() for k in s.parameters)


def test_an_absolute_path_and_a_section_sigma(tmp_path):
    _calibration(tmp_path / 'cal.yaml')
    other = tmp_path / 'sub'
    other.mkdir()
    data = yaml.safe_load(TEMPLATE.read_text())
    data['robot']['calibration_file'] = str(tmp_path / 'cal.yaml')
    del data['rfid_localizer']['ros__parameters']['fusion.rssi_offset_sigma_db']
    path = other / 'robot.yaml'
    path.write_text(yaml.safe_dump(data))
    specs = {s.name: s for s in hardware_system(str(path))}
    assert specs['rfid_localizer'].parameters['fusion.rssi_offset_sigma_db'] == 1.0


@pytest.mark.parametrize(('calibration', 'sections', 'reason'), [
    ('absent.yaml', {}, 'robot.calibration_file: .*absent.yaml: cannot read'),
    ('bad.yaml', {}, 'robot.calibration_file: .*ranges_m'),
    ('cal.yaml', {'rfid_reader': {'sensor.levels': 4}},
     'rfid_reader sets sensor.levels: robot.calibration_file gives'),
    ('cal.yaml', {'rfid_localizer': {'fusion.rssi_offset_db': -3.0}},
     'rfid_localizer sets fusion.rssi_offset_db'),
    ('cal.yaml', {'rfid_localizer': {'calibration_file': 'x.yaml'}},
     'rfid_localizer sets calibration_file'),
    ('cal.yaml', {'rfid_planner': {'sensor.reader': 'paper'}}, 'rfid_planner sets sensor.reader'),
])
def test_a_bad_calibration_or_a_second_source_is_refused(tmp_path, calibration, sections,
                                                         reason):
    _calibration(tmp_path / 'cal.yaml')
    doc = yaml.safe_load((tmp_path / 'cal.yaml').read_text())
    doc[gc.FILE_KEY]['ranges_m'][2] = 0.1
    (tmp_path / 'bad.yaml').write_text(yaml.safe_dump(doc))
    with pytest.raises(ValueError, match=reason):
        hardware_system(_robot_file(tmp_path, calibration, **sections))


def test_a_calibration_file_that_is_not_a_path_is_refused(tmp_path):
    data = yaml.safe_load(TEMPLATE.read_text())
    data['robot']['calibration_file'] = 3
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match='calibration_file must be a path'):
        hardware_system(str(path))


def test_the_calibration_system_on_a_robot_and_in_simulation(tmp_path):
    from rfid_bringup.system import calibration_system
    data = yaml.safe_load(TEMPLATE.read_text())
    data['robot'].update(antenna_x=0.12, odom_topic='/base/odom')
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump(data))
    node = {'output': str(tmp_path / 'cal.yaml'), 'tag_distance': 3.0}
    specs = {s.name: s for s in calibration_system(node, config=str(path))}
    # the planner and the localizer do not run: the calibration node owns the procedure
    assert set(specs) == {'motion_executor', 'rfid_reader', 'rfid_guided_calibration'}
    cal = specs['rfid_guided_calibration']
    assert cal.parameters['pointing'] == 'base' and cal.parameters['antenna.x'] == 0.12
    assert ('odom', '/base/odom') in cal.remappings
    assert specs['rfid_reader'].parameters['backend'] == 'serial'
    sim = {s.name: s for s in calibration_system(node, sim_truth='physical-typical')}
    assert sim['rfid_reader'].parameters['tag_x'] == 3.0
    assert sim['rfid_reader'].parameters['sim.truth'] == 'physical-typical'
    assert all(s.parameters.get('use_sim_time') for n, s in sim.items() if n != 'wmr_sim')
    for bad in ({}, {'config': str(path), 'sim_truth': 'physical-typical'}):
        with pytest.raises(ValueError, match='one of them'):
            calibration_system(node, **bad)


def test_every_reader_pointing_can_be_calibrated():
    # calibration_system hands the reader's pointing to the calibration node, which must take
    # each (an LLRP reader with an antenna per port included).
    from rfid_localizer.guided_calibration_node import POINTINGS as CALIBRATED
    from rfid_reader_driver.reader_core import POINTINGS as READER
    assert set(READER) <= set(CALIBRATED)


def test_a_robot_whose_calibration_is_missing_can_calibrate_again(tmp_path):
    from rfid_bringup.system import calibration_system
    data = yaml.safe_load(TEMPLATE.read_text())
    data['robot']['calibration_file'] = 'gone.yaml'
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match='gone.yaml'):
        hardware_system(str(path))
    node = {'output': str(tmp_path / 'gone.yaml'), 'tag_distance': 3.0}
    names = {s.name for s in calibration_system(node, config=str(path))}
    assert 'rfid_guided_calibration' in names
