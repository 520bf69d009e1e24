"""The closed loop reaches the tag with the serial reader backend in place of the simulated one.

One process: the simulated base, a reader node with ``backend: serial`` on the M100 pty
emulator, the localizer, the planner and the monitor. The emulator answers inventories as the
simulated sensor model says a tag at the target would, from the robot's true pose and the
antenna angle of the read in progress (``pointing: pan``: this test is the pan unit, it
answers every command with the commanded angle and remembers it).

Serial exchanges take real wall time while the rest runs in simulated time: the real-time
factor and the read period leave each read about 50 ms of wall time, several times what a
read takes through the emulator at 115200 baud.
"""

from __future__ import annotations

import math
import threading

from loop_record import assert_still_during, complete_scans, record_reads_and_motion, stamp_ns
import numpy as np
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64
from test_closed_loop import _check, _params

from rfid_bringup.approach_monitor import ApproachMonitor
from rfid_core.equivalent_models import rssi_model_for
from rfid_core.sensor_model import DEFAULT_LEVELS, range_table_for_levels
from rfid_core.units import paper_xy_to_base
from rfid_interfaces.msg import RfidRead
from rfid_localizer.localizer_node import LocalizerNode
from rfid_motion.executor_core import on_simulated_clock
from rfid_motion.motion_executor import MotionExecutor
from rfid_mpc_planner.planner_node import PlannerNode
from rfid_reader_driver.emulator import M100Emulator
from rfid_reader_driver.reader_node import ReaderNode
from rfid_ros.testing import stop_spinning, wait_while_spinning
from wmr_sim.wmr_sim_node import WmrSimNode

TARGET = paper_xy_to_base(150.0, 120.0)  # (1.2, -1.5) m
EPC = 'E28011700000020ABCDEF001'
OFFSET_DBM = 12.0  # the reader's default serial.power_offset_dbm (8 levels: 2.96 .. 24 dBm)
# A slow clock: under load, a wall-clock delay of the executor or the reader is RTF times
# as long on the simulated clock its windows and timeouts run on.
RTF = 4.0
READ_PERIOD = 0.2  # simulated s: 50 ms of wall time a read at RTF 4
WALL_TIMEOUT = 120.0
NAMESPACE = '/t_closed_loop_serial'


class ModelTag:
    """``tags_for`` of the emulator: the sensor model at the true pose and antenna angle."""

    def __init__(self, sim: WmrSimNode, tag_xy: tuple[float, float]) -> None:
        self.model = range_table_for_levels(DEFAULT_LEVELS)  # the nodes' default plan
        # the M100 reports the backscatter's power: the localizer's RSSI model, to the dBm
        self.rssi = rssi_model_for(self.model)
        self.sim = sim
        self.tag_xy = tag_xy
        self.angle: float | None = None  # set by the pan unit, read by the emulator thread
        self.unknown = 0
        self._lock = threading.Lock()

    def point(self, angle: float) -> None:
        with self._lock:
            self.angle = angle

    def _index(self, values, value: float) -> int | None:
        return next((i for i, v in enumerate(values) if math.isclose(v, value, abs_tol=1e-6)),
                    None)

    def __call__(self, power_dbm: float) -> list[tuple[str, float]]:
        with self._lock:
            angle = self.angle
        plan = self.model.plan
        i = self._index(plan.intensities_db, power_dbm - OFFSET_DBM)
        j = None if angle is None else self._index(plan.angles, angle)
        if i is None or j is None:
            self.unknown += 1
            return []
        x, y = self.sim.robot.true_pose.to_local(*self.tag_xy)
        if self.model.p_found(x, y)[i, j] < 0.5:
            return []
        return [(EPC, float(np.rint(self.rssi.predicted_dbm(x, y)[i, j])))]


class Observer(Node):
    """The pan unit, and a record of the reads and of the base's motion."""

    def __init__(self, context, tag: ModelTag) -> None:
        super().__init__('observer', namespace=NAMESPACE, context=context)
        self.tag = tag
        self.commands: list[float] = []
        self.reads: list[RfidRead] = []
        self.motion: list[tuple[int, bool]] = []  # (odom stamp ns, moving)
        self._state = self.create_publisher(Float64, 'rfid/antenna/state', 10)
        self.create_subscription(Float64, 'rfid/antenna/command', self._on_command, 10)
        record_reads_and_motion(self, self.reads, self.motion)

    def _on_command(self, msg: Float64) -> None:
        self.commands.append(msg.data)
        self.tag.point(msg.data)
        self._state.publish(Float64(data=msg.data))


def test_serial_reader_in_the_closed_loop_reaches_the_tag(context, fast_thread_switching):
    tx, ty = TARGET
    sim = WmrSimNode(namespace=NAMESPACE, context=context,
                     parameter_overrides=_params(real_time_factor=RTF))
    tag = ModelTag(sim, TARGET)
    with M100Emulator(tag, max_power_dbm=26.0, hardware='M100 26dBm V1.0') as emulator:
        reader = ReaderNode(namespace=NAMESPACE, context=context, parameter_overrides=_params(
            use_sim_time=True, backend='serial', **{'serial.port': emulator.path},
            target_epc=EPC, **{'serial.power_offset_dbm': OFFSET_DBM}, pointing='pan',
            read_period=READ_PERIOD, scan_when_still=True))
        nodes = [
            sim, reader,
            LocalizerNode(namespace=NAMESPACE, context=context,
                          parameter_overrides=_params(use_sim_time=True)),
            PlannerNode(namespace=NAMESPACE, context=context,
                        parameter_overrides=_params(use_sim_time=True, alpha=0.5)),
            Observer(context, tag),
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
            assert health.connected and health.hardware == 'M100 26dBm V1.0'
            assert health.max_power_dbm == 26.0
            assert health.counters['timeouts'] == 0, health.counters
            # Every read was made at a power of the plan and with the antenna at a scan angle.
            assert tag.unknown == 0
            assert set(observer.commands) <= set(reader.scanner.plan.angles)
            # scan_when_still: every complete scan was taken while the base stood still, and
            # a scan with a read made while the base moved (odometry says so on both sides of
            # the read's stamp: the read was made before the reader heard of the motion) was
            # aborted. One side alone is the base settling as a scan begins.
            motion = sorted(observer.motion)
            moved_scans = set()
            for r in observer.reads:
                t = stamp_ns(r)
                before = [m for s, m in motion if s <= t]
                after = [m for s, m in motion if s > t]
                if (r.status == RfidRead.STATUS_OK and before and before[-1] and after
                        and after[0]):
                    moved_scans.add(r.scan_id)
            complete = complete_scans(observer.reads, reader.scanner.plan.n_reads)
            assert not moved_scans & {scan[0].scan_id for scan in complete}
            assert len(moved_scans) <= reader.health.counters['aborted_scans']
            assert len(complete) >= len(monitor.record.windows)
            assert_still_during(complete, observer.motion)
            # The emulated tag answered in complete scans (one may find nothing: the tag
            # behind the robot after a window that passed it, the search's look back).
            assert any(any(r.found for r in scan) for scan in complete)
        finally:
            stop_spinning(executor)
            for n in nodes + [monitor]:
                n.destroy_node()
