"""Under a namespace every node takes its installed YAML, and all its names follow it.

The installed files' keys are ``/**/<node>``: a node started with ``-r __ns:=/robot1`` matches
them (a plain ``<node>:`` key matches the root namespace only, and the file was silently
ignored). The graph names of each node are in its namespace, except the few that are global by
convention.
"""

from __future__ import annotations

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
import pytest
from rclpy.parameter import Parameter
import yaml

from rfid_bringup.bag_recorder import BagRecorder
from rfid_bringup.system import sim_system
from rfid_core.names import ROS_TOPICS, SHARED_TOPICS
from rfid_localizer.localizer_node import LocalizerNode
from rfid_motion.motion_executor import MotionExecutor
from rfid_mpc_planner.planner_node import PlannerNode
from rfid_reader_driver.reader_node import ReaderNode
from rfid_ros.testing import wait_until
from wmr_sim.wmr_sim_node import WmrSimNode

# Node name -> (class, a parameter, a value unlike its default).
NODES = {
    'wmr_sim': (WmrSimNode, 'max_wheel_speed', 0.4),
    'rfid_reader': (ReaderNode, 'read_period', 0.2),
    'rfid_localizer': (LocalizerNode, 'method', 'grid'),
    'rfid_planner': (PlannerNode, 'alpha', 0.3),
    'motion_executor': (MotionExecutor, 'rate_hz', 25.0),
    'bag_recorder': (BagRecorder, 'queue_depth', 7),
}
# Names every robot shares: /diagnostics (one aggregator for all, statuses named by the node's
# full name), /clock (remapped to <ns>/clock by the bringup when robots have clocks of their
# own), /tf and /tf_static (frame ids carry the namespace instead), and rclcpp's own.
GLOBAL = {*SHARED_TOPICS, '/clock', *ROS_TOPICS}


def _spec(name: str):
    specs = sim_system(record='unused', namespace='robot1')
    return next(s for s in specs if s.name == name)


def _installed_yaml(name: str) -> Path:
    spec = _spec(name)
    return Path(get_package_share_directory(spec.package)) / 'config' / spec.config


def _extra(name: str, tmp_path: Path) -> list[Parameter]:
    # The recorder opens its bag at start: a fresh directory of this test.
    return [Parameter('output', value=str(tmp_path / 'bag'))] if name == 'bag_recorder' else []


@pytest.mark.parametrize('name', list(NODES))
def test_the_installed_yaml_is_keyed_for_any_namespace(name):
    data = yaml.safe_load(_installed_yaml(name).read_text())
    assert list(data) == [f'/**/{name}']
    assert 'ros__parameters' in data[f'/**/{name}']


@pytest.mark.parametrize('name', list(NODES))
def test_a_node_in_a_namespace_takes_its_yamls_values(context, tmp_path, name):
    make, param, value = NODES[name]
    data = yaml.safe_load(_installed_yaml(name).read_text())
    key = next(iter(data))
    assert data[key]['ros__parameters'][param] != value, 'pick a value the file does not hold'
    data[key]['ros__parameters'][param] = value
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(data))
    node = make(context=context, namespace=f'/t_ns_yaml_{name}',
                cli_args=['--ros-args', '--params-file', str(path)],
                parameter_overrides=_extra(name, tmp_path))
    try:
        assert node.get_fully_qualified_name() == f'/t_ns_yaml_{name}/{name}'
        assert node.params[param] == value
    finally:
        node.destroy_node()


@pytest.mark.parametrize('name', list(NODES))
def test_every_topic_of_a_namespaced_node_is_in_its_namespace_or_global(context, tmp_path,
                                                                        name):
    make = NODES[name][0]
    ns = f'/t_ns_topics_{name}'
    node = make(context=context, namespace=ns, parameter_overrides=_extra(name, tmp_path))
    try:
        def names() -> set[str]:
            return {t for query in (node.get_publisher_names_and_types_by_node,
                                    node.get_subscriber_names_and_types_by_node,
                                    node.get_service_names_and_types_by_node)
                    for t, _ in query(name, ns)}
        # The node's own graph entries appear once discovery has seen them.
        assert wait_until(lambda: '/diagnostics' in names(), 10.0)
        stray = {t for t in names() if t not in GLOBAL and not t.startswith(ns + '/')}
        assert not stray, f'{name} names outside {ns}: {sorted(stray)}'
    finally:
        node.destroy_node()
