"""Two simulated robots in one ROS domain, each in its own namespace, each after its own tag.

Each robot is the four executables of the bringup under ``--namespace`` (its own wmr_sim and
its own clock, ``<ns>/clock``); both arrive at their own tag, and neither hears the other: every
read on a robot's topic names its own tag, only its own nodes are on its topics, and its base
and localizer counted exactly what its own planner and reader sent.
"""

from __future__ import annotations

from collections import defaultdict
import os

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from system_rig import start_after_base

from rfid_bringup.approach_monitor import ApproachMonitor
from rfid_bringup.bringup import System
from rfid_bringup.system import clock_remapping, sim_system
from rfid_core.names import ROS_TOPICS, SHARED_TOPICS
from rfid_core.units import paper_xy_to_base
from rfid_interfaces.msg import MotionCommand, RfidRead, TargetEstimate
from rfid_ros.testing import spin_until, stop_spinning

RTF = 10.0  # two robots' processes share the cores: a slower clock than one robot's tests
WALL_TIMEOUT = 240.0
ROBOTS = {
    '/t_ns_robot1': (paper_xy_to_base(150.0, 120.0), 'E28011606000020663A1B2C3'),
    '/t_ns_robot2': (paper_xy_to_base(150.0, 50.0), 'E2801160600002066300D00D'),
}
TOPICS = ('rfid/reads', 'rfid/estimate', 'cmd_motion', 'odom')
GLOBAL = {*SHARED_TOPICS, '/clock', *ROS_TOPICS}


class Spy(Node):
    """In the root namespace: what goes over each robot's topics, and /diagnostics."""

    def __init__(self, context) -> None:
        super().__init__('t_ns_spy', context=context)
        self.epcs: dict[str, set[str]] = defaultdict(set)
        self.reads: dict[str, int] = defaultdict(int)
        self.estimates: dict[str, int] = defaultdict(int)
        self.moves: dict[str, int] = defaultdict(int)
        self.status: dict[str, dict[str, str]] = {}
        self.status_count: dict[str, int] = defaultdict(int)
        for ns in ROBOTS:
            self.create_subscription(RfidRead, f'{ns}/rfid/reads',
                                     lambda m, ns=ns: self._on_read(ns, m), 100)
            self.create_subscription(TargetEstimate, f'{ns}/rfid/estimate',
                                     lambda m, ns=ns: self.estimates.__setitem__(
                                         ns, self.estimates[ns] + 1), 100)
            self.create_subscription(MotionCommand, f'{ns}/cmd_motion',
                                     lambda m, ns=ns: self._on_command(ns, m), 100)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 100)

    def _on_read(self, ns: str, msg: RfidRead) -> None:
        self.reads[ns] += 1
        if msg.found:
            self.epcs[ns].add(msg.epc)

    def _on_command(self, ns: str, msg: MotionCommand) -> None:
        if msg.mode == MotionCommand.MOVE:
            self.moves[ns] += 1

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            self.status[s.name] = {kv.key: kv.value for kv in s.values}
            self.status_count[s.name] += 1

    def counter(self, node: str, key: str) -> int:
        return int(self.status.get(node, {}).get(f'count.{key}', 0))


def _monitor(context, ns: str, target) -> ApproachMonitor:
    # The robot's monitor: in its namespace, on its clock.
    remaps = [a for old, new in clock_remapping(ns) for a in ('-r', f'{old}:={new}')]
    return ApproachMonitor(context=context, namespace=ns, cli_args=['--ros-args', *remaps],
                           parameter_overrides=[
                               Parameter('use_sim_time', value=True),
                               Parameter('target_x', value=target[0]),
                               Parameter('target_y', value=target[1]),
                               Parameter('quiet', value=True)])


def test_two_robots_in_one_domain_each_reach_their_own_tag_without_hearing_the_other(
        context, tmp_path):
    spy = Spy(context)
    monitors = {ns: _monitor(context, ns, target) for ns, (target, _) in ROBOTS.items()}
    executor = SingleThreadedExecutor(context=context)
    for n in (spy, *monitors.values()):
        executor.add_node(n)
    systems = {}
    try:
        for ns, ((tx, ty), epc) in ROBOTS.items():
            specs = sim_system(tx, ty, alpha=0.5, real_time_factor=RTF, namespace=ns,
                               overrides={'rfid_reader': {'tag_epc': epc}})
            systems[ns] = System(specs, log_dir=tmp_path / ns.strip('/'), env=dict(os.environ))
            systems[ns].start('wmr_sim')
        assert spin_until(executor, lambda: all(m.connected for m in monitors.values()), 60.0)
        for ns, system in systems.items():
            start_after_base(system, executor, monitors[ns])

        def alive() -> bool:
            return all(all(s.alive().values()) for s in systems.values())
        spin_until(executor, lambda: all(m.done for m in monitors.values()) or not alive(),
                   WALL_TIMEOUT)
        assert alive(), 'a node died; logs in ' + str(tmp_path)
        # The readers keep scanning after the arrival: stop them, so that the counts of each
        # base and localizer settle (their statuses report them once a simulated second).
        for system in systems.values():
            assert system.stop('rfid_reader') == {'rfid_reader': 0}
        # The executor counts the planner's windows (MOVEs) it is given; the base then hears
        # only cmd_vel.
        names = {ns: (f'{ns[1:]}/motion_executor: executor',
                      f'{ns[1:]}/rfid_localizer: localizer')
                 for ns in ROBOTS}

        def settled() -> bool:
            # What each base and localizer counted is what went over its own topics: a base
            # that also heard the other planner, or a second localizer on the topic, never
            # settles there.
            return all(spy.counter(base, 'move_commands') == spy.moves[ns]
                       and spy.counter(localizer, 'estimates') == spy.estimates[ns]
                       for ns, (base, localizer) in names.items())
        spin_until(executor, settled, 30.0)
        for ns, (_, epc) in ROBOTS.items():
            record = monitors[ns].record
            assert record.outcome == 'arrived', f'{ns}: {record.summary()}'
            assert record.final_true_range < record.eps, f'{ns}: {record.summary()}'
            # Only this robot's tag was read on its topic.
            assert spy.epcs[ns] == {epc}, (ns, spy.epcs[ns])
            # Each node of this robot listens and talks in its namespace (or on a global topic).
            for node in ('wmr_sim', 'rfid_localizer', 'rfid_planner', 'motion_executor'):
                for query in (spy.get_subscriber_names_and_types_by_node,
                              spy.get_publisher_names_and_types_by_node):
                    stray = [t for t, _ in query(node, ns)
                             if not t.startswith(ns + '/') and t not in GLOBAL]
                    assert not stray, (ns, node, stray)
            # Only this robot's nodes are on its topics (the spy aside).
            for topic in TOPICS:
                for info in (spy.get_publishers_info_by_topic(f'{ns}/{topic}')
                             + spy.get_subscriptions_info_by_topic(f'{ns}/{topic}')):
                    assert info.node_namespace in (ns, '/'), (topic, info.node_namespace)
                    assert info.node_namespace == ns or info.node_name == 't_ns_spy'
            # Its base counted its own planner's windows and no other's; its localizer's
            # estimates are the ones on its topic and no other localizer's.
            base, localizer = names[ns]
            assert spy.moves[ns] == len(record.windows) >= 1, (ns, spy.moves[ns])
            assert spy.counter(base, 'move_commands') == spy.moves[ns], spy.status[base]
            assert spy.counter(localizer, 'estimates') == spy.estimates[ns] >= 1, \
                spy.status[localizer]
        # The two robots read at once, not one after the other.
        assert all(spy.reads[ns] > 0 for ns in ROBOTS)
    finally:
        for system in systems.values():
            system.stop()
        stop_spinning(executor)
        for n in (spy, *monitors.values()):
            n.destroy_node()
