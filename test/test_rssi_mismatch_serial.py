"""The closed loop with the serial backend on an emulated M100 that does not match its model.

One process, as ``test_closed_loop_serial``: the simulated base, a reader node with
``backend: serial`` on the M100 pty emulator, the localizer, the planner and the monitor. The
emulator answers as a *truth* reader whose every read range is 20 % longer than the
localizer's model (:class:`~rfid_reader_driver.emulator.ReaderTags` over the simulated
backend with a scaled :class:`~rfid_sim.truth_readers.TruthReader`), with the RSSI that
reader would report (the reverse-link budget, noise, whole dBm, through the M100 frames).

What it measures: whether the adaptive localizer (the range scale learnt jointly with the
position, the reads' RSSI used) brings the loop to the tag with a reader it was not told
about. The fused localizer with the same reader stops about 0.5 m short believing it has
arrived (the headless evaluator, this target, every seed); the adaptive one without RSSI does
not arrive within the window budget there. This test holds the adaptive loop with RSSI to
arriving for real, with the scale it learnt along the approach above 1.
"""

from __future__ import annotations

import math
import threading

from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64
from test_closed_loop import _check, _params

from rfid_bringup.approach_monitor import ApproachMonitor
from rfid_core.sensor_model import DEFAULT_LEVELS, range_table_for_levels
from rfid_core.units import paper_xy_to_base
from rfid_interfaces.msg import RfidRead, TargetEstimate
from rfid_localizer.localizer_node import LocalizerNode
from rfid_motion.executor_core import on_simulated_clock
from rfid_motion.motion_executor import MotionExecutor
from rfid_mpc_planner.planner_node import PlannerNode
from rfid_reader_driver.emulator import M100Emulator, ReaderTags
from rfid_reader_driver.reader_node import ReaderNode
from rfid_reader_driver.sim_backend import SimBackend
from rfid_ros.testing import stop_spinning, wait_while_spinning
from rfid_sim.truth_readers import TruthReader
from wmr_sim.wmr_sim_node import WmrSimNode

TARGET = paper_xy_to_base(150.0, 120.0)  # (1.2, -1.5) m
EPC = 'E28011700000020ABCDEF002'
OFFSET_DBM = 12.0  # the reader's default serial.power_offset_dbm (8 levels: 2.96 .. 24 dBm)
RANGE_SCALE = 1.2  # the emulated reader reaches 20 % further than the localizer's model
# A slow clock: under load, a wall-clock delay of the executor or the reader is RTF times
# as long on the simulated clock its windows and timeouts run on.
RTF = 4.0
READ_PERIOD = 0.2  # simulated s: 50 ms of wall time a read at RTF 4
WALL_TIMEOUT = 180.0
NAMESPACE = '/t_rssi_mismatch_serial'


class PanUnit(Node):
    """The pan unit (answers every command with the commanded angle), and a record of the
    reads and the estimates."""

    def __init__(self, context) -> None:
        super().__init__('pan_unit', namespace=NAMESPACE, context=context)
        self._lock = threading.Lock()
        self._angle: float | None = None
        self.reads: list[RfidRead] = []
        self.estimates: list[TargetEstimate] = []
        self._state = self.create_publisher(Float64, 'rfid/antenna/state', 10)
        self.create_subscription(Float64, 'rfid/antenna/command', self._on_command, 10)
        self.create_subscription(RfidRead, 'rfid/reads', self.reads.append, 100)
        self.create_subscription(TargetEstimate, 'rfid/estimate', self.estimates.append, 10)

    def angle(self) -> float | None:
        with self._lock:
            return self._angle

    def _on_command(self, msg: Float64) -> None:
        with self._lock:
            self._angle = msg.data
        self._state.publish(Float64(data=msg.data))


def test_adaptive_loop_reaches_the_tag_with_a_longer_reader_on_the_serial_line(
        context, fast_thread_switching):
    tx, ty = TARGET
    sim = WmrSimNode(namespace=NAMESPACE, context=context,
                     parameter_overrides=_params(real_time_factor=RTF))
    pan = PanUnit(context)
    model = range_table_for_levels(DEFAULT_LEVELS)  # the nodes' default plan
    truth = TruthReader(model, range_scale=RANGE_SCALE)
    backend = SimBackend(model, tx, ty, EPC, pose=lambda: sim.robot.true_pose, seed=3,
                         truth=truth)
    tags = ReaderTags(backend, OFFSET_DBM, pan.angle)
    with M100Emulator(tags, max_power_dbm=26.0, hardware='M100 26dBm V1.0') as emulator:
        reader = ReaderNode(namespace=NAMESPACE, context=context, parameter_overrides=_params(
            use_sim_time=True, backend='serial', **{'serial.port': emulator.path},
            target_epc=EPC, **{'serial.power_offset_dbm': OFFSET_DBM}, pointing='pan',
            read_period=READ_PERIOD, scan_when_still=True))
        localizer = LocalizerNode(namespace=NAMESPACE, context=context,
                                  parameter_overrides=_params(
                                      use_sim_time=True, method='adaptive',
                                      **{'fusion.use_rssi': True}))
        planner = PlannerNode(namespace=NAMESPACE, context=context,
                              parameter_overrides=_params(use_sim_time=True, alpha=0.5))
        monitor = ApproachMonitor(namespace=NAMESPACE, context=context,
                                  parameter_overrides=_params(
                                      use_sim_time=True, target_x=tx, target_y=ty, quiet=True))
        # the simulated base takes cmd_vel: the executor runs the planner's windows on it
        base = MotionExecutor(namespace=NAMESPACE, context=context,
                              parameter_overrides=_params(use_sim_time=True,
                                                          **on_simulated_clock(RTF)))
        nodes = [sim, reader, localizer, planner, pan, monitor, base]
        executor = MultiThreadedExecutor(num_threads=4, context=context)
        for n in nodes:
            executor.add_node(n)
        try:
            wait_while_spinning(executor, lambda: monitor.done, WALL_TIMEOUT)
            # the emulator answered every read, at the plan's powers and angles
            assert tags.unknown == 0 and tags.answered > 0
            found = [r for r in pan.reads if r.status == RfidRead.STATUS_OK and r.found]
            assert found and all(math.isfinite(r.rssi) and r.rssi == round(r.rssi)
                                 for r in found), 'the reads carry the M100 RSSI'
            assert not any(localizer.health.counters[k] for k in localizer.health.counters
                           if k.startswith('rssi_ignored'))
            _check(monitor)
            assert monitor.record.success, monitor.record.summary()
            assert planner.outcome == 'arrived'
            # The localizer learnt a reader longer than its model along the approach. In
            # the last half metre its scale is overconfident and can fall back towards 1
            # (docs/readers.md, "How fast the scale is learnt"): there the arrival rests on the
            # innermost level's answer, not on the scale, so that is not what is held here.
            along = [e for e in pan.estimates if e.found and e.range >= 0.5]
            assert along, 'no estimate beyond half a metre'
            assert along[-1].range_scale > 1.0, [
                (e.range, e.range_scale, e.range_scale_stddev) for e in pan.estimates]
        finally:
            stop_spinning(executor)
            for n in nodes:
                n.destroy_node()
