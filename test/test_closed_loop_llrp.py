"""The closed loop reaches the tag through the LLRP backend and a reader that is not ours,
with an antenna per scan angle (``pointing: ports``): no scan turns the robot.

One process: the simulated base, a reader node with ``backend: llrp`` on llrpkit's
LLRPEmulator (through rfid_reader_driver/test/llrp_rig.py), the localizer, the planner and
the monitor. The emulator answers each inventory as the simulated sensor model says a tag at
the target would, from the robot's true pose, for the ROSpec's antenna port (its mount angle)
and transmit power. Its power table is Impinj-like, 0.25 dB steps, here from 10 to 33 dBm: the
nodes' default plan (8 levels, -9.04 .. 12 dB) at 21 dBm offset is 11.96 .. 33 dBm, each level
within 0.04 dB of a table entry.

LLRP exchanges take real wall time while the rest runs in simulated time: the real-time
factor and the read period leave each read 100 ms of wall time, more than twice what a read
takes through the emulator.
"""

from __future__ import annotations

import os
import sys

from loop_record import assert_still_during, complete_scans, record_reads_and_motion
import numpy as np
import pytest
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from test_closed_loop import _check, _params

from rfid_bringup.approach_monitor import ApproachMonitor
from rfid_core.equivalent_models import rssi_model_for
from rfid_core.sensor_model import DEFAULT_LEVELS, range_table_for_levels
from rfid_core.units import paper_xy_to_base
from rfid_interfaces.msg import MotionCommand, RfidRead
from rfid_localizer.localizer_node import LocalizerNode
from rfid_motion.executor_core import on_simulated_clock
from rfid_motion.motion_executor import MotionExecutor
from rfid_mpc_planner.planner_node import PlannerNode
from rfid_reader_driver.reader_node import ReaderNode
from rfid_ros.testing import stop_spinning, wait_while_spinning
from wmr_sim.wmr_sim_node import WmrSimNode

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                'rfid_reader_driver', 'test'))
llrp_rig = pytest.importorskip('llrp_rig')

TARGET = paper_xy_to_base(150.0, 120.0)  # (1.2, -1.5) m
EPC = 'E28011700000020ABCDEF001'
OFFSET_DBM = 21.0
TOP_DBM = 33.0
RTF = 4.0
READ_PERIOD = 0.4  # simulated s: 100 ms of wall time a read at RTF 4
WALL_TIMEOUT = 240.0
NAMESPACE = '/t_closed_loop_llrp'


class ModelTag:
    """The emulator's answer: the sensor model at the true pose and the port's angle."""

    def __init__(self, sim: WmrSimNode) -> None:
        self.model = range_table_for_levels(DEFAULT_LEVELS)  # the nodes' default plan
        self.rssi = rssi_model_for(self.model)
        self.sim = sim
        self.angles = self.model.plan.angles  # port i + 1 is mounted at angles[i]
        self.unknown = 0

    def __call__(self, port: int, dbm: float) -> tuple[bool, float]:
        levels = self.model.plan.intensities_db
        # The table entry nearest the level (llrp.power_tolerance_db 0.2).
        i = next((k for k, v in enumerate(levels) if abs(v - (dbm - OFFSET_DBM)) <= 0.2), None)
        if i is None or not 1 <= port <= len(self.angles):
            self.unknown += 1
            return False, -90.0
        j = port - 1
        x, y = self.sim.robot.true_pose.to_local(*TARGET)
        if self.model.p_found(x, y)[i, j] < 0.5:
            return False, -90.0
        return True, float(np.rint(self.rssi.predicted_dbm(x, y)[i, j]))


class Observer(Node):
    """A record of the reads, of the reader's commands and of the base's motion."""

    def __init__(self, context) -> None:
        super().__init__('observer', namespace=NAMESPACE, context=context)
        self.reads: list[RfidRead] = []
        self.motion: list[tuple[int, bool]] = []
        self.turns: list[MotionCommand] = []
        record_reads_and_motion(self, self.reads, self.motion)
        self.create_subscription(MotionCommand, 'cmd_motion', self._on_cmd, 50)

    def _on_cmd(self, msg: MotionCommand) -> None:
        if msg.mode == MotionCommand.MOVE and msg.distance == 0.0 and 'reader' in msg.reason:
            self.turns.append(msg)


# In the full set (RFID_TEST_FULL=1): 90 s of wall clock, and its check that no scan overlaps
# the robot's motion has failed now and then on a loaded machine (a scan's read stamps against
# the odometry's, cause not yet found); the backend's and the node's LLRP tests run always.
@pytest.mark.full
def test_llrp_reader_with_an_antenna_per_angle_reaches_the_tag(context, fast_thread_switching):
    tx, ty = TARGET
    loop = llrp_rig.Loop()
    sim = WmrSimNode(namespace=NAMESPACE, context=context,
                     parameter_overrides=_params(real_time_factor=RTF))
    tag = ModelTag(sim)
    emulator = llrp_rig.PhysicsEmulator(EPC, tag, quarter_db_to=TOP_DBM)
    loop.run(emulator.start())
    levels: dict = {}
    angles = list(tag.angles)
    nodes = []
    try:
        reader = ReaderNode(namespace=NAMESPACE, context=context, parameter_overrides=_params(
            use_sim_time=True, backend='llrp', target_epc=EPC, pointing='ports',
            read_period=READ_PERIOD, scan_when_still=True, **levels, **{
                'llrp.host': '127.0.0.1', 'llrp.port': emulator.port,
                'llrp.power_offset_dbm': OFFSET_DBM, 'llrp.ports': [1, 2, 3],
                'llrp.port_angles': angles}))
        nodes = [
            sim, reader,
            LocalizerNode(namespace=NAMESPACE, context=context,
                          parameter_overrides=_params(use_sim_time=True, **levels)),
            PlannerNode(namespace=NAMESPACE, context=context,
                        parameter_overrides=_params(use_sim_time=True, alpha=0.5, **levels)),
            Observer(context),
            MotionExecutor(namespace=NAMESPACE, context=context,
                           parameter_overrides=_params(use_sim_time=True,
                                                       **on_simulated_clock(RTF))),
        ]
        monitor = ApproachMonitor(namespace=NAMESPACE, context=context,
                                  parameter_overrides=_params(
                                      use_sim_time=True, target_x=tx, target_y=ty, quiet=True))
        executor = MultiThreadedExecutor(num_threads=4, context=context)
        for n in nodes + [monitor]:
            executor.add_node(n)
        try:
            wait_while_spinning(executor, lambda: monitor.done, WALL_TIMEOUT)
            _check(monitor)
            assert monitor.record.success
            assert nodes[3].outcome == 'arrived'
            observer = nodes[4]
            health = reader.backend.health()
            assert health.connected and 'Impinj' in health.hardware
            assert health.counters['request_timeouts'] == 0, health.counters
            assert tag.unknown == 0  # every read at a plan power, on a mounted port
            assert observer.turns == []  # no scan turned the robot
            complete = complete_scans(observer.reads, reader.scanner.plan.n_reads)
            assert len(complete) >= len(monitor.record.windows)
            assert_still_during(complete, observer.motion)
            assert all({r.antenna_port for r in scan} == {1, 2, 3} for scan in complete)
            found = [r for scan in complete for r in scan if r.found]
            assert found and all(r.reported & RfidRead.REPORTED_PHASE for r in found)
        finally:
            stop_spinning(executor)
            for n in nodes + [monitor]:
                n.destroy_node()
    finally:
        loop.run(emulator.stop())
        loop.close()
