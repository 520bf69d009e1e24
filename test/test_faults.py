"""The closed loop fails safe: a node killed mid-approach stops the robot, and the approach
completes once the node is back.

The executables run as separate processes (as `ros2 run` starts them); a probe in this
process watches odometry, commands and /diagnostics on simulated time. While the robot is
driving a window, one node is SIGKILLed, as a crash would end it:

- the localizer: the planner loses the estimate publisher's liveliness and commands STOP,
  holding the approach;
- the planner: the motion executor loses the last live writer of cmd_motion and stops the
  robot by itself.

The robot must be standing still within the liveliness lease (wall clock, so times the
real-time factor in simulated time) plus one window. The node is then restarted and the
approach must end arrived, inside eps. `pytest -s` prints the figures.
"""

from __future__ import annotations

import os

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from system_rig import start_after_base

from rfid_bringup.approach_monitor import ApproachMonitor
from rfid_bringup.bringup import System
from rfid_bringup.system import sim_system
from rfid_core.units import paper_xy_to_base
from rfid_interfaces.msg import MotionCommand
from rfid_ros.testing import spin_until

TARGET = paper_xy_to_base(150.0, 120.0)
# Slow enough that a window's drive lasts longer than the liveliness lease: the stop seen is
# the fault's, not the window's natural end.
RTF = 5.0
LEASE_OFFERED = 0.1   # s, wall clock
LEASE_REQUESTED = 0.3  # s, wall clock
WINDOW = 10.0          # s, simulated
WALL_TIMEOUT = 60.0
# A restarted localizer starts its belief over, near the tag where one scan says little:
# arrival asks for two range stddevs of margin inside eps rather than half of one.
OVERRIDES = {
    'motion_executor': {'command_lease': LEASE_REQUESTED},
    'rfid_localizer': {'liveliness_lease': LEASE_OFFERED},
    'rfid_planner': {'liveliness_lease': LEASE_OFFERED, 'estimate_lease': LEASE_REQUESTED,
                     'window': WINDOW, 'arrival_confidence': 2.0},
}
# The safety requirement: standing still within the lease (plus a scheduling margin of
# half a wall second) and one window of simulated time.
STOP_BOUND = (LEASE_REQUESTED + 0.5) * RTF + WINDOW


def _stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


class Probe(Node):
    """Odometry (is the robot moving, since when standing), commands and base health."""

    def __init__(self, context) -> None:
        super().__init__('fault_probe', context=context,
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
        self.t = 0.0
        self.moving = False
        self.still_since: float | None = None
        self.commands: list[MotionCommand] = []
        self.base_status: list[str] = []
        self.create_subscription(Odometry, 'odom', self._on_odom, 50)
        self.create_subscription(MotionCommand, 'cmd_motion', self.commands.append, 10)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)

    def _on_odom(self, msg: Odometry) -> None:
        self.t = _stamp(msg.header)
        twist = msg.twist.twist
        self.moving = abs(twist.linear.x) > 1e-6 or abs(twist.angular.z) > 1e-6
        if self.moving:
            self.still_since = None
        elif self.still_since is None:
            self.still_since = self.t

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.base_status += [s.message for s in msg.status
                             if s.name == 'motion_executor: executor']

    def moves(self) -> int:
        return sum(c.mode == MotionCommand.MOVE for c in list(self.commands))

    def holds(self) -> list[str]:
        return [c.reason for c in list(self.commands)
                if c.mode == MotionCommand.STOP and c.reason.startswith('hold: ')]


def _kill_and_restart(context, tmp_path, victim: str) -> tuple[ApproachMonitor, Probe, dict]:
    tx, ty = TARGET
    monitor = ApproachMonitor(context=context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('target_x', value=tx),
        Parameter('target_y', value=ty), Parameter('quiet', value=True)])
    probe = Probe(context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(monitor)
    executor.add_node(probe)
    specs = sim_system(tx, ty, alpha=0.5, real_time_factor=RTF, overrides=OVERRIDES)
    figures: dict[str, float] = {}
    if victim == 'rfid_localizer':
        def noticed() -> bool:
            return any('estimate publisher lost' in r for r in probe.holds())
    else:
        def noticed() -> bool:
            return 'stopped: no live writer of cmd_motion' in probe.base_status
    try:
        with System(specs, log_dir=tmp_path, env=dict(os.environ)) as system:
            system.start('wmr_sim')
            assert spin_until(executor, lambda: monitor.connected, 60.0)
            start_after_base(system, executor, monitor)
            # Mid-approach: the robot drives its second window.
            assert spin_until(executor, lambda: probe.moves() >= 2 and probe.moving,
                              WALL_TIMEOUT), 'the approach never reached a second window'
            system.kill(victim)
            t_kill = probe.t
            assert spin_until(executor, lambda: probe.still_since is not None, WALL_TIMEOUT)
            figures['time_to_stop'] = probe.still_since - t_kill
            # The fault is reported (the planner holds, or the base says why it stopped);
            # the robot stands still until the node is back.
            moves_at_kill = probe.moves()
            assert spin_until(executor, noticed, WALL_TIMEOUT), 'the fault went unnoticed'
            assert not probe.moving and probe.moves() == moves_at_kill
            t_restart = probe.t
            system.start(victim)
            assert spin_until(executor, lambda: probe.moves() > moves_at_kill, WALL_TIMEOUT), \
                'the approach did not resume'
            figures['restart_to_move'] = probe.t - t_restart
            spin_until(executor, lambda: monitor.done or not all(system.alive().values()),
                       WALL_TIMEOUT)
            figures['restart_to_end'] = probe.t - t_restart
    finally:
        executor.shutdown()
        monitor.destroy_node()
        probe.destroy_node()
    print(f'\n{victim} killed at t={t_kill:.2f} s (sim, RTF {RTF:g}): robot standing still '
          f'after {figures["time_to_stop"]:.2f} s (bound {STOP_BOUND:.1f} s); restarted, '
          f'moving again after {figures["restart_to_move"]:.2f} s, approach over after '
          f'{figures["restart_to_end"]:.2f} s; {monitor.record.summary()}')
    return monitor, probe, figures


def _arrived(monitor: ApproachMonitor) -> None:
    record = monitor.record
    assert monitor.done, 'the approach did not finish'
    assert record.outcome == 'arrived', record.summary()
    assert record.final_true_range < record.eps, record.summary()


def test_a_killed_localizer_stops_the_robot_and_the_approach_resumes(context, tmp_path):
    monitor, probe, figures = _kill_and_restart(context, tmp_path, 'rfid_localizer')
    assert 0.0 <= figures['time_to_stop'] <= STOP_BOUND
    assert any('estimate publisher lost' in r for r in probe.holds()), probe.holds()
    _arrived(monitor)


def test_a_killed_planner_stops_the_robot_and_a_new_one_completes(context, tmp_path):
    monitor, probe, figures = _kill_and_restart(context, tmp_path, 'rfid_planner')
    assert 0.0 <= figures['time_to_stop'] <= STOP_BOUND
    assert 'stopped: no live writer of cmd_motion' in probe.base_status
    _arrived(monitor)
