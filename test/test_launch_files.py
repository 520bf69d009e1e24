"""The launch files' node lists, built the way ``ros2 launch`` builds them.

``launch`` and ``launch_ros`` are not installable here, so minimal stand-ins of the five
names the files use are put in ``sys.modules``: a launch argument's value is read from a
dict, ``Node`` and ``LifecycleNode`` keep their keyword arguments. What is tested is the
files' own code: their arguments, their defaults, and how the values reach the system table.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
import sys
import types

from ament_index_python.packages import get_package_share_directory
import pytest
import yaml


class _Config:
    def __init__(self, name: str) -> None:
        self.name = name

    def perform(self, context: dict[str, str]) -> str:
        return context[self.name]


class _Argument:
    def __init__(self, name: str, default_value: str = '') -> None:
        self.name, self.default_value = name, default_value


class _Function:
    def __init__(self, function) -> None:
        self.function = function


def _node(**kwargs) -> dict:
    return {**kwargs, 'lifecycle': False}


def _lifecycle_node(*, name, namespace, **kwargs) -> dict:
    # launch_ros's LifecycleNode takes name and namespace as required keywords.
    return {**kwargs, 'name': name, 'namespace': namespace, 'lifecycle': True}


@pytest.fixture
def load_launch(monkeypatch):
    launch = types.ModuleType('launch')
    launch.LaunchDescription = list
    actions = types.ModuleType('launch.actions')
    actions.DeclareLaunchArgument, actions.OpaqueFunction = _Argument, _Function
    substitutions = types.ModuleType('launch.substitutions')
    substitutions.LaunchConfiguration = _Config
    launch_ros = types.ModuleType('launch_ros')
    ros_actions = types.ModuleType('launch_ros.actions')
    ros_actions.Node, ros_actions.LifecycleNode = _node, _lifecycle_node
    for name, module in (('launch', launch), ('launch.actions', actions),
                         ('launch.substitutions', substitutions), ('launch_ros', launch_ros),
                         ('launch_ros.actions', ros_actions)):
        monkeypatch.setitem(sys.modules, name, module)

    def load(name: str):
        path = Path(get_package_share_directory('rfid_bringup')) / 'launch' / name
        spec = importlib.util.spec_from_file_location(path.stem.replace('.', '_'), path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    return load


def _launch(module, **values) -> dict[str, dict]:
    """The nodes the file starts for these argument values (the rest at their defaults)."""
    description = module.generate_launch_description()
    arguments = {a.name: a.default_value for a in description if isinstance(a, _Argument)}
    unknown = set(values) - set(arguments)
    assert not unknown, f'no such launch argument: {unknown}'
    function, = (a for a in description if isinstance(a, _Function))
    return {n['name']: n for n in function.function({**arguments, **values})}


def _params(node: dict) -> dict:
    yaml_file, values = node['parameters']
    assert Path(yaml_file).is_file()
    return values


def test_sim_launch_defaults_start_the_simulated_chain_on_the_default_reader(load_launch):
    nodes = _launch(load_launch('sim_approach.launch.py'))
    assert set(nodes) == {'wmr_sim', 'rfid_reader', 'rfid_localizer', 'rfid_planner',
                          'motion_executor'}
    assert all('sensor.reader' not in _params(n) for n in nodes.values())
    assert _params(nodes['rfid_reader'])['tag_x'] == 1.2


def test_sim_launch_reader_argument_reaches_reader_localizer_and_planner(load_launch):
    nodes = _launch(load_launch('sim_approach.launch.py'), reader='paper', alpha='0.3',
                    mode='paper', method='grid', namespace='robot1')
    for name in ('rfid_reader', 'rfid_localizer', 'rfid_planner'):
        assert _params(nodes[name])['sensor.reader'] == 'paper'
        assert nodes[name]['namespace'] == '/robot1'
    assert _params(nodes['rfid_planner'])['alpha'] == 0.3
    assert _params(nodes['rfid_localizer'])['method'] == 'grid'


def test_sim_launch_refuses_an_unknown_reader(load_launch):
    with pytest.raises(ValueError, match='reader'):
        _launch(load_launch('sim_approach.launch.py'), reader='nope')


def test_robot_launch_starts_the_robot_file_and_checks_dry_run(load_launch):
    module = load_launch('robot_approach.launch.py')
    nodes = _launch(module)
    assert 'wmr_sim' not in nodes and {'rfid_reader', 'motion_executor'} <= set(nodes)
    assert _params(nodes['motion_executor']).get('dry_run') is True
    with pytest.raises(ValueError, match='dry_run'):
        _launch(module, dry_run='maybe')


@pytest.mark.parametrize('name, values', [
    ('sim_approach.launch.py', {}), ('sim_approach.launch.py', {'namespace': 'robot1'}),
    ('robot_approach.launch.py', {})])
def test_the_reader_starts_as_a_lifecycle_node_that_activates_itself(load_launch, name, values):
    nodes = _launch(load_launch(name), **values)
    assert nodes['rfid_reader']['lifecycle'] is True
    assert nodes['rfid_reader']['namespace'] == ('/robot1' if values else '')
    assert not any(n['lifecycle'] for k, n in nodes.items() if k != 'rfid_reader')
    # Nothing in the launch turns the reader's own autostart off, and its YAML has it on.
    yaml_file, overrides = nodes['rfid_reader']['parameters']
    with open(yaml_file) as f:
        defaults = yaml.safe_load(f)
    assert next(iter(defaults.values()))['ros__parameters']['autostart'] is True
    assert overrides.get('autostart', True) is True
