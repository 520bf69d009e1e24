"""The hardware profile: the four nodes of a real robot from one robot file, no simulator,
no /clock, a dry run that keeps the base still, and a robot file whose names the nodes
declare."""

from __future__ import annotations

import importlib
from pathlib import Path

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
import pytest
import yaml

from rfid_bringup.system import (
    DRY_RUN_TURNS,
    HARDWARE_NODES,
    HARDWARE_START_ORDER,
    hardware_system,
    PLANNED_MOTION,
)

TEMPLATE = Path(__file__).resolve().parents[1] / 'config' / 'robot.yaml'
NODE_MODULES = {'rfid_reader': 'rfid_reader_driver.reader_node',
                'rfid_localizer': 'rfid_localizer.localizer_node',
                'rfid_planner': 'rfid_mpc_planner.planner_node'}


def _write(tmp_path: Path, data: dict) -> str:
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_the_template_gives_four_wall_clock_nodes_on_the_bases_topics():
    specs = {s.name: s for s in hardware_system(str(TEMPLATE))}
    assert set(specs) == set(HARDWARE_NODES) == set(HARDWARE_START_ORDER)
    assert all(s.parameters['use_sim_time'] is False for s in specs.values())
    assert not any(s.package == 'wmr_sim' for s in specs.values())
    executor = specs['motion_executor']
    assert (executor.package, executor.executable) == ('rfid_motion', 'motion_executor')
    assert dict(executor.remappings) == {'cmd_vel': '/cmd_vel', 'odom': '/odom'}
    assert dict(specs['rfid_reader'].remappings) == {'odom': '/odom'}
    assert specs['rfid_reader'].parameters['backend'] == 'serial'
    assert specs['rfid_reader'].parameters['serial.port'] == '/dev/ttyUSB0'
    # The template is a dry run: the executor is told, and the antenna is not turned by
    # the base (the turns would never come).
    assert executor.parameters['dry_run'] is True
    assert specs['rfid_reader'].parameters['pointing'] == 'none'


def test_driving_keeps_the_files_pointing_and_tells_the_executor_nothing(tmp_path):
    specs = {s.name: s for s in hardware_system(str(TEMPLATE), dry_run=False)}
    assert 'dry_run' not in specs['motion_executor'].parameters
    assert specs['rfid_reader'].parameters['pointing'] == 'base'



def test_a_dry_run_keeps_an_llrp_reader_with_an_antenna_per_port_pointing_by_ports(tmp_path):
    data = yaml.safe_load(TEMPLATE.read_text())
    data['rfid_reader']['ros__parameters'].update({
        'backend': 'llrp', 'llrp.host': '192.168.1.20', 'pointing': 'ports',
        'llrp.ports': [1, 2, 3], 'llrp.port_angles': [-0.7853981633974483, 0.0,
                                                       0.7853981633974483]})
    specs = {s.name: s for s in hardware_system(_write(tmp_path, data))}
    reader = specs['rfid_reader'].parameters
    assert specs['motion_executor'].parameters['dry_run'] is True
    assert (reader['backend'], reader['pointing']) == ('llrp', 'ports')
    assert reader['llrp.ports'] == [1, 2, 3]
    # Nothing turns the robot: the localizer and planner are not told of turns.
    assert 'base_pointing' not in specs['rfid_localizer'].parameters


def test_a_dry_run_with_turns_lets_the_reader_turn_and_the_planner_drive_nothing(tmp_path):
    specs = {s.name: s for s in hardware_system(str(TEMPLATE), dry_run=DRY_RUN_TURNS)}
    # The executor runs (the reader's turns), the reader points by turning the base, and
    # the planner's windows go where nothing executes them.
    assert 'dry_run' not in specs['motion_executor'].parameters
    assert specs['rfid_reader'].parameters['pointing'] == 'base'
    assert dict(specs['rfid_planner'].remappings) == {'cmd_motion': PLANNED_MOTION}
    assert not specs['motion_executor'].remappings or \
        'cmd_motion' not in dict(specs['motion_executor'].remappings)
    data = yaml.safe_load(TEMPLATE.read_text())
    data['robot']['dry_run'] = DRY_RUN_TURNS
    specs = {s.name: s for s in hardware_system(_write(tmp_path, data))}
    assert dict(specs['rfid_planner'].remappings) == {'cmd_motion': PLANNED_MOTION}


def test_base_pointing_tells_the_localizer_and_the_planner_of_the_turns(tmp_path):
    specs = {s.name: s for s in hardware_system(str(TEMPLATE), dry_run=False)}
    reader = specs['rfid_reader'].parameters
    localizer = specs['rfid_localizer'].parameters
    assert localizer['base_pointing'] is True
    assert localizer['base_pointing_tolerance'] == reader['pan_tolerance']
    # A window (10 s) and a scan of four turns of 6 s, the reads and the pause, with margin.
    assert specs['rfid_planner'].parameters['estimate_timeout'] == pytest.approx(
        10.0 + 4 * 6.0 + 24 * 0.1 + 2.0 + 5.0)
    # A fixed antenna: nothing is added; a section that says otherwise wins.
    dry = {s.name: s for s in hardware_system(str(TEMPLATE), dry_run=True)}
    assert 'base_pointing' not in dry['rfid_localizer'].parameters
    assert 'estimate_timeout' not in dry['rfid_planner'].parameters
    data = yaml.safe_load(TEMPLATE.read_text())
    data['rfid_planner']['ros__parameters']['estimate_timeout'] = 60.0
    specs = {s.name: s for s in hardware_system(_write(tmp_path, data), dry_run=False)}
    assert specs['rfid_planner'].parameters['estimate_timeout'] == 60.0


def test_topics_parameters_and_overrides_come_from_the_file(tmp_path):
    path = _write(tmp_path, {
        'robot': {'cmd_vel_topic': '/diff_drive_controller/cmd_vel',
                  'odom_topic': '/diff_drive_controller/odom', 'dry_run': False},
        'rfid_reader': {'ros__parameters': {'serial.port': '/dev/rfid', 'target_epc': 'E2AA'}},
        'motion_executor': {'ros__parameters': {'twist_stamped': True}}})
    specs = {s.name: s for s in hardware_system(
        path, overrides={'rfid_planner': {'eps': 0.5}})}
    executor = specs['motion_executor']
    assert executor.parameters['twist_stamped'] is True
    assert dict(executor.remappings)['cmd_vel'] == '/diff_drive_controller/cmd_vel'
    assert dict(specs['rfid_localizer'].remappings)['odom'] == '/diff_drive_controller/odom'
    assert specs['rfid_reader'].parameters['serial.port'] == '/dev/rfid'
    assert specs['rfid_reader'].parameters['target_epc'] == 'E2AA'
    assert specs['rfid_planner'].parameters['eps'] == 0.5


@pytest.mark.parametrize('data, says', [
    ({'rfid_readr': {}}, 'unknown section(s) rfid_readr'),
    ({'robot': {'cmd_vel': '/x'}}, 'unknown robot setting(s) cmd_vel'),
    ({'robot': {'odom_topic': ''}}, 'robot.odom_topic must be a topic name'),
    ({'robot': {'dry_run': 'yes'}}, 'robot.dry_run must be true, false or turns'),
    ({'rfid_reader': {'ros__parameters': [1]}}, 'rfid_reader must hold ros__parameters'),
    ([1, 2], 'not a mapping'),
    # Parameters written directly under the node would be ignored: refused instead.
    ({'motion_executor': {'max_linear_speed': 0.05}},
     'found max_linear_speed directly under motion_executor'),
    ({'robot': [1, 2]}, 'the robot section must be a mapping of settings'),
    ({'robot': {'cmd_vel_topic': '/odom', 'odom_topic': 'odom'}},
     'robot.cmd_vel_topic and robot.odom_topic are both'),
    ({'robot': {'odom_topic': '/odom?x'}}, 'is not a ROS topic name'),
    ({'rfid_reader': {'ros__parameters': {'target_epc': None}}}, 'target_epc has no value'),
    ({'rfid_planner': {'ros__parameters': {'fault_statuses': ['a', 1]}}},
     'fault_statuses must be a list of values of one type'),
    ({'rfid_planner': {'ros__parameters': {'eps': {'x': [{'y': 1}]}}}},
     'eps.x must be a list of values of one type'),
])
def test_a_bad_robot_file_is_refused_with_the_reason(tmp_path, data, says):
    with pytest.raises(ValueError, match=None) as err:
        hardware_system(_write(tmp_path, data))
    assert says in str(err.value)


@pytest.mark.parametrize('node', sorted(NODE_MODULES))
def test_every_name_in_the_template_is_a_parameter_of_its_node(node):
    declared = {p.name for p in importlib.import_module(NODE_MODULES[node]).PARAMS}
    section = yaml.safe_load(TEMPLATE.read_text())[node]['ros__parameters'] or {}
    assert set(section) <= declared, set(section) - declared


def test_the_executors_names_in_the_template_are_its_parameters():
    try:
        share = Path(get_package_share_directory('rfid_motion'))
    except PackageNotFoundError:
        pytest.skip('rfid_motion is not in this workspace')
    defaults = yaml.safe_load((share / 'config' / 'motion_executor.yaml').read_text())
    declared = set(defaults['/**/motion_executor']['ros__parameters'])
    section = yaml.safe_load(TEMPLATE.read_text())['motion_executor']['ros__parameters']
    assert set(section) <= declared, set(section) - declared
    assert 'dry_run' in declared, 'the executor has no dry_run parameter'


@pytest.mark.parametrize('text, says', [
    # 499 bytes that expand to hundreds of megabytes of parameters.
    ('a: &a [x, x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n'
     'rfid_reader:\n  ros__parameters:\n    c: [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]\n',
     'line 2: YAML alias *a: aliases are not allowed'),
    ('robot:\n\tdry_run: true\n', 'line 2, column 1: not valid YAML'),
    ('robot:\n  dry_run: true\0\n', 'line 2: a NUL byte'),
    ('robot: {dry_run: true\n', 'not valid YAML'),
    ('robot: {dry_run: \xe9}\n'.encode('latin-1'), 'not UTF-8'),
    ('#' * (2 << 20), 'larger than'),
])
def test_a_hostile_robot_file_is_one_line_of_refusal(tmp_path, text, says):
    path = tmp_path / 'robot.yaml'
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ValueError) as err:
        hardware_system(str(path))
    assert says in str(err.value) and '\n' not in str(err.value)


def test_nested_names_are_flattened_and_typed_values_kept(tmp_path):
    path = _write(tmp_path, {'rfid_reader': {'ros__parameters': {
        'serial': {'port': '/dev/rfid'}, 'target_epc': '300833'}}})
    reader = {s.name: s for s in hardware_system(path)}['rfid_reader']
    assert reader.parameters['serial.port'] == '/dev/rfid'
    assert reader.parameters['target_epc'] == '300833'


@pytest.mark.parametrize('dry_run, data', [(True, {}), (None, {'robot': {'dry_run': True}})])
def test_a_dry_run_cannot_be_undone_by_an_override(tmp_path, dry_run, data):
    with pytest.raises(ValueError, match='contradicts --set motion_executor.dry_run=False'):
        hardware_system(_write(tmp_path, data), dry_run,
                        {'motion_executor': {'dry_run': False}})
    specs = hardware_system(_write(tmp_path, data), False, {'motion_executor': {'dry_run': True}})
    assert {s.name: s for s in specs}['motion_executor'].parameters['dry_run'] is True
