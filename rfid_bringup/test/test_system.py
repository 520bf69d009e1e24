"""The system table: which nodes, with which parameters, and what the runner passes them."""

from __future__ import annotations

import pytest
import yaml

from rfid_bringup.bringup import write_params_file
from rfid_bringup.system import NodeSpec, parse_overrides, sim_system


def test_the_simulated_system_is_the_nodes_of_the_loop():
    specs = sim_system()
    assert [s.name for s in specs] == ['wmr_sim', 'rfid_reader', 'rfid_localizer',
                                       'rfid_planner', 'motion_executor']
    assert {s.package for s in specs} == {'wmr_sim', 'rfid_reader_driver', 'rfid_localizer',
                                          'rfid_mpc_planner', 'rfid_motion'}
    # Every node but the clock's source runs on simulated time.
    assert all(s.parameters.get('use_sim_time') for s in specs if s.name != 'wmr_sim')


def test_the_target_goes_to_the_simulated_reader_and_overrides_win():
    specs = {s.name: s for s in sim_system(2.0, 0.5, overrides={'rfid_planner': {'eps': 0.2},
                                                                'rfid_reader': {'tag_x': 3.0}})}
    assert specs['rfid_reader'].parameters['tag_x'] == 3.0
    assert specs['rfid_reader'].parameters['tag_y'] == 0.5
    assert specs['rfid_planner'].parameters['eps'] == 0.2


def test_recording_adds_the_recorder_with_the_run_in_its_metadata(tmp_path):
    bag = tmp_path / 'bag'
    specs = sim_system(1.2, -1.5, overrides={'rfid_planner': {'eps': 0.25}}, record=str(bag))
    recorder = specs[-1]
    assert (recorder.package, recorder.executable) == ('rfid_bringup', 'bag_recorder')
    assert recorder.parameters['output'] == str(bag)
    assert 'target_x=1.2' in recorder.parameters['metadata']
    assert 'eps=0.25' in recorder.parameters['metadata']


def test_the_params_file_keeps_each_values_type_under_the_nodes_full_name(tmp_path):
    values = {'flag': True, 'n': 2, 'x': 0.5, 'epc': '0123', 'word': 'true',
              'names': ['a: b', 'c'], 'mixed': [1, 2.5], 'empty': []}
    path = write_params_file(NodeSpec('p', 'e', 'rfid_planner', 'c.yaml', values,
                                      namespace='/robot1'), tmp_path)
    doc = yaml.safe_load(path.read_text())
    assert doc == {'/robot1/rfid_planner': {'ros__parameters': {**values,
                                                                'mixed': [1.0, 2.5]}}}
    assert '&' not in path.read_text()  # no anchors: rcl does not read them


def test_overrides_from_the_command_line_are_typed_per_node():
    got = parse_overrides(['rfid_planner.alpha=0.3', 'rfid_reader.seed=7',
                           'rfid_planner.autostart=false', 'rfid_localizer.method=grid'])
    assert got == {'rfid_planner': {'alpha': 0.3, 'autostart': False},
                   'rfid_reader': {'seed': 7}, 'rfid_localizer': {'method': 'grid'}}
    assert isinstance(got['rfid_reader']['seed'], int)
    # Quotes make a string of what would be a number.
    assert parse_overrides(["rfid_reader.target_epc='0123'"]) == {
        'rfid_reader': {'target_epc': '0123'}}


@pytest.mark.parametrize('item', ['alpha=0.3', 'rfid_planner.alpha', '.alpha=1', 'node.=1'])
def test_an_override_not_of_the_form_node_param_value_is_refused(item):
    with pytest.raises(ValueError, match='NODE.PARAM=VALUE'):
        parse_overrides([item])


def test_the_executor_allows_the_wall_clock_delay_scaled_by_the_real_time_factor():
    specs = {s.name: s for s in sim_system(real_time_factor=20.0)}
    assert specs['motion_executor'].parameters['max_command_age'] == 20.0
    assert specs['motion_executor'].parameters['follow_timeout'] == 20.0
    # Odometry's age is not scaled: the executor steers on it.
    assert 'odom_timeout' not in specs['motion_executor'].parameters
    assert specs['motion_executor'].parameters['use_sim_time'] is True


def test_the_planner_runs_with_its_own_alpha_mode_and_eps_unless_asked_otherwise():
    from rfid_bringup.system import planner_value
    from rfid_mpc_planner.config import MpcConfig
    specs = sim_system()
    planner = next(s for s in specs if s.name == 'rfid_planner')
    # its YAML decides: the system sets neither
    assert 'alpha' not in planner.parameters and 'mode' not in planner.parameters
    assert (planner_value(specs, 'alpha'), planner_value(specs, 'mode'),
            planner_value(specs, 'eps')) == (MpcConfig.alpha, MpcConfig.mode, MpcConfig.eps)
    # an option, and an override over it
    specs = sim_system(alpha=0.3, mode='paper', overrides={'rfid_planner': {'alpha': 0.7,
                                                                            'eps': 0.25}})
    assert (planner_value(specs, 'alpha'), planner_value(specs, 'mode'),
            planner_value(specs, 'eps')) == (0.7, 'paper', 0.25)


@pytest.mark.parametrize('overrides, words', [
    ({'rfid_planner': {'max_speed': 0.3}}, 'max_linear_speed 0.25'),
    ({'motion_executor': {'max_window': 5.0}}, 'max_window (5.0 s)'),
    ({'rfid_localizer': {'sensor.levels': 4}}, 'the scan plans differ'),
    ({'rfid_reader': {'sensor.levels': 6}}, 'reader_node: 6 levels'),
    ({'rfid_planner': {'sensor.reader': 'paper'}}, 'planner_node: 4 levels'),
])
def test_a_system_whose_nodes_disagree_is_refused_with_the_rule(overrides, words):
    with pytest.raises(ValueError, match='the nodes disagree') as err:
        sim_system(overrides=overrides)
    assert words in str(err.value)


def test_what_each_node_may_choose_alone_is_no_disagreement():
    # the simulated reader's truth (its read ranges), and each node's rates of misses and
    # false reads, are the node's own; so is a slower planner, and the localizer's belief
    # over the same plan (docs/belief.md, "On a robot")
    sim_system(overrides={'rfid_reader': {'sensor.levels': 0, 'sensor.model': 'range_table',
                                          'sensor.intensities_db': [
                                              -9.04, -6.03, -3.02, -0.01, 3.0, 6.0, 9.0, 12.0],
                                          'sensor.ranges': [0.3, 0.4, 0.55, 0.75, 1.1, 2.2,
                                                            3.3, 4.4], 'sensor.p_miss': 0.1},
                          'rfid_planner': {'max_speed': 0.1},
                          'rfid_localizer': {'sensor.model': 'link_budget',
                                             'sensor.offset_dbm': 2.6762,
                                             'sensor.softness_db': 1.6539866862653763,
                                             'fusion.radius': 4.4}})
