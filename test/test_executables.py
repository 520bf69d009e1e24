"""Every executable resolves through the ament index exactly as `ros2 run` finds it."""

from pathlib import Path
import subprocess

from ament_index_python.packages import get_package_share_directory
import pytest
import rclpy
import yaml

from rfid_bringup.bringup import node_command, resolve_executable
from rfid_bringup.system import NodeSpec, sim_system

EXECUTABLES = [
    ('rfid_reader_driver', 'reader_node'),
    ('rfid_localizer', 'localizer_node'),
    ('rfid_mpc_planner', 'planner_node'),
    ('wmr_sim', 'wmr_sim_node'),
    ('rfid_bringup', 'approach_monitor'),
    ('rfid_eval', 'evaluate'),
    ('rfid_bringup', 'bag_recorder'),
    ('rfid_eval', 'plot_run'),
    ('rfid_localizer', 'calibrate'),
    ('rfid_reader_driver', 'reader_emulator'),
]


@pytest.mark.parametrize('package, executable', EXECUTABLES)
def test_executable_resolves_like_ros2_run(package, executable):
    path = resolve_executable(package, executable)
    assert path.parent.name == package and path.parent.parent.name == 'lib'


def test_missing_executable_is_reported():
    with pytest.raises(FileNotFoundError):
        resolve_executable('wmr_sim', 'no_such_node')


@pytest.mark.parametrize('module, package, config', [
    ('rfid_reader_driver.reader_node', 'rfid_reader_driver', 'reader_node.yaml'),
    ('rfid_localizer.localizer_node', 'rfid_localizer', 'localizer_node.yaml'),
    ('rfid_localizer.guided_calibration_node', 'rfid_localizer', 'guided_calibration.yaml'),
    ('rfid_mpc_planner.planner_node', 'rfid_mpc_planner', 'planner_node.yaml'),
    ('wmr_sim.wmr_sim_node', 'wmr_sim', 'wmr_sim_node.yaml'),
    ('rfid_bringup.bag_recorder', 'rfid_bringup', 'bag_recorder.yaml'),
])
def test_installed_yaml_holds_exactly_the_declared_defaults(module, package, config):
    import importlib
    params = importlib.import_module(module).PARAMS
    path = Path(get_package_share_directory(package)) / 'config' / config
    data = yaml.safe_load(path.read_text())
    (node, section), = data.items()
    values = section['ros__parameters']
    declared = {p.name: list(p.default) if isinstance(p.default, tuple) else p.default
                for p in params}
    assert values == declared


def test_the_nodes_default_plan_is_the_evaluators_and_the_m100_can_send_it():
    from rfid_core.sensor_model import level_set
    from rfid_eval.evaluate import DEFAULT_LEVELS
    from rfid_reader_driver.reader_node import PARAMS as READER_PARAMS
    from rfid_reader_driver.serial_backend import power_plan_problem
    from rfid_ros.sensor_params import SENSOR_PARAMS
    levels, = (p.default for p in SENSOR_PARAMS if p.name == 'sensor.levels')
    assert levels == DEFAULT_LEVELS
    serial = {p.name: p.default for p in READER_PARAMS if p.name.startswith('serial.')}
    intensities, _ = level_set(levels)
    assert power_plan_problem(intensities, serial['serial.power_offset_dbm'],
                              serial['serial.max_power_dbm']) is None


def test_bringup_command_carries_params_and_yaml(tmp_path):
    spec = sim_system(1.0, 2.0, alpha=0.3)[3]
    cmd = node_command(spec, tmp_path)
    assert cmd[0].endswith('lib/rfid_mpc_planner/planner_node')
    files = [cmd[i + 1] for i, a in enumerate(cmd) if a == '--params-file']
    assert files[0].endswith('planner_node.yaml') and '__node:=rfid_planner' in cmd
    assert yaml.safe_load(Path(files[1]).read_text())['/rfid_planner']['ros__parameters'][
        'alpha'] == 0.3
    assert not any(a == '-p' for a in cmd)


def _parameters_rcl_reads(cmd: list[str], name: str, namespace: str) -> dict[str, object]:
    """The parameter overrides rcl parses from ``cmd``'s ROS arguments for the node."""
    from rclpy.context import Context
    from rclpy.node import Node
    ctx = Context()
    rclpy.init(args=['node', *cmd[cmd.index('--ros-args'):]], context=ctx)
    try:
        node = Node(name, namespace=namespace or None, context=ctx,
                    automatically_declare_parameters_from_overrides=True)
        values = {n: p.value for n, p in node._parameters.items()}
        node.destroy_node()
        return values
    finally:
        rclpy.try_shutdown(context=ctx)


def test_parameters_reach_the_node_with_their_yaml_types(tmp_path):
    """A quoted all-digit EPC stays a string, names holding ': ' stay whole, a float stays
    a float: the parameters go as a params file, not as -p strings that rcl retypes."""
    spec = NodeSpec('rfid_mpc_planner', 'planner_node', 'rfid_planner', 'planner_node.yaml',
                    {'fault_statuses': ['rfid_localizer: localizer', 'rfid_reader: reader'],
                     'eps': 1.0, 'use_sim_time': False}, namespace='/robot1')
    values = _parameters_rcl_reads(node_command(spec, tmp_path), 'rfid_planner', '/robot1')
    assert values['fault_statuses'] == ['rfid_localizer: localizer', 'rfid_reader: reader']
    assert isinstance(values['eps'], float) and values['use_sim_time'] is False
    spec = NodeSpec('rfid_reader_driver', 'reader_node', 'rfid_reader', 'reader_node.yaml',
                    {'target_epc': '300833', 'sensor.ranges': [4, 3.5, 3, 2.5]})
    values = _parameters_rcl_reads(node_command(spec, tmp_path), 'rfid_reader', '')
    assert values['target_epc'] == '300833'
    assert values['sensor.ranges'] == [4.0, 3.5, 3.0, 2.5]
    # Digits PyYAML would write plain (not a number to it) that rcl would read as one.
    spec = NodeSpec('rfid_reader_driver', 'reader_node', 'rfid_reader', 'reader_node.yaml',
                    {'target_epc': '0123456789'})
    values = _parameters_rcl_reads(node_command(spec, tmp_path), 'rfid_reader', '')
    assert values['target_epc'] == '0123456789'


@pytest.mark.parametrize('package, executable, bad', [
    ('rfid_mpc_planner', 'planner_node', 'alpha:=1.5'),
    ('rfid_mpc_planner', 'planner_node', 'standoff:=0.5'),
    ('rfid_localizer', 'localizer_node', 'method:=magic'),
    ('rfid_reader_driver', 'reader_node', 'sensor.ranges:=[4.0, 3.0, 2.0, 1.0]'),
    ('wmr_sim', 'wmr_sim_node', 'max_speed:=-1.0'),
    ('rfid_bringup', 'bag_recorder', 'storage:=rosbag1'),
])
def test_a_bad_parameter_stops_the_node_with_a_reason(package, executable, bad):
    exe = resolve_executable(package, executable)
    proc = subprocess.run([str(exe), '--ros-args', '-p', bad], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert 'invalid parameters' in proc.stderr


@pytest.mark.parametrize('package, executable', EXECUTABLES[:4] + [EXECUTABLES[6]])
@pytest.mark.parametrize('args, says', [
    (['-p', 'read_period'], "Couldn't parse parameter override rule"),
    (['--params-file', '/nonexistent.yaml'], "Couldn't parse params file"),
    (['-p', 'no_such_parameter:=1'], 'unknown no_such_parameter; valid names: '),
])
def test_a_bad_command_line_stops_the_node_with_a_reason(package, executable, args, says,
                                                         tmp_path):
    """A malformed override, a missing params file or a misspelt name: exit 2 and one line
    that says which, never a traceback and never a node running on defaults."""
    exe = resolve_executable(package, executable)
    proc = subprocess.run([str(exe), '--ros-args', *args], capture_output=True, text=True,
                          timeout=60, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert says in proc.stderr and 'Traceback' not in proc.stderr
