"""The simulated system's start order (rfid_bringup.system.START_ORDER) misses nothing: each
node, when it starts, publishes its listed topic, and every node of the system that listens
to that topic is already up (the base, or a node started before it)."""

from __future__ import annotations

from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rfid_bringup.system import sim_system, START_ORDER
from rfid_localizer.localizer_node import LocalizerNode
from rfid_motion.motion_executor import MotionExecutor
from rfid_mpc_planner.planner_node import PlannerNode
from rfid_reader_driver.reader_node import ReaderNode
from rfid_ros.testing import stop_spinning, wait_while_spinning
from wmr_sim.wmr_sim_node import WmrSimNode

NODES = {'wmr_sim': WmrSimNode, 'rfid_reader': ReaderNode, 'rfid_localizer': LocalizerNode,
         'rfid_planner': PlannerNode, 'motion_executor': MotionExecutor}


def _topics(node: Node, kind: str) -> set[str]:
    get = (node.get_publisher_names_and_types_by_node if kind == 'pub'
           else node.get_subscriber_names_and_types_by_node)
    return {name for name, _ in get(node.get_name(), node.get_namespace())}


def test_each_node_starts_after_every_node_that_listens_to_it(context):
    specs = sim_system()
    assert {s.name for s in specs} == set(NODES)
    nodes = {s.name: NODES[s.name](context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in s.parameters.items()]) for s in specs}
    executor = MultiThreadedExecutor(num_threads=3, context=context)
    for n in nodes.values():
        executor.add_node(n)
    try:
        assert all(n.get_name() == name for name, n in nodes.items())
        # Some publishers come once their listener is seen (the executor's cmd_vel takes
        # the type the base subscribes with).
        assert wait_while_spinning(executor, lambda: all(
            f'/{topic}' in _topics(nodes[name], 'pub') for name, topic in START_ORDER), 30.0), \
            {name: _topics(nodes[name], 'pub') for name, _ in START_ORDER}
        started = {'wmr_sim'}  # the base is the clock: it comes first
        for name, topic in START_ORDER:
            assert f'/{topic}' in _topics(nodes[name], 'pub'), (name, topic)
            listeners = {other for other, n in nodes.items() if f'/{topic}' in _topics(n, 'sub')}
            assert listeners, f'nothing listens to {topic}'
            assert listeners <= started, f'{name} starts before {listeners - started} hear it'
            started.add(name)
        assert started == set(nodes)
    finally:
        stop_spinning(executor)
        for n in nodes.values():
            n.destroy_node()
