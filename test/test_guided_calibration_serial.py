"""The guided calibration end to end, with the serial emulator answering as a physical reader.

One process: the simulated base (its odometry with noise: the calibration sees odometry
only), a reader node with ``backend: serial`` on the M100 pty emulator, the motion executor,
and the guided calibration node driving the procedure through ``cmd_motion``. The emulator
answers every inventory from a physical reader's link budget
(:class:`~rfid_reader_driver.emulator.PhysicalTags`) for the tag at its spot, from the robot's
true pose and the antenna's angle (``pointing: pan``: this test is the pan unit). The
calibration written must be the reader's, within the tolerances of a short procedure, and the
robot file must take it.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Float64
from test_closed_loop import _params
import yaml

from rfid_bringup.system import hardware_system
from rfid_core import guided_calibration as gc
from rfid_core.sensor_model import DEFAULT_LEVELS, range_table_for_levels
from rfid_localizer.guided_calibration_node import GuidedCalibrationNode
from rfid_motion.executor_core import on_simulated_clock
from rfid_motion.motion_executor import MotionExecutor
from rfid_reader_driver.emulator import M100Emulator, PhysicalTags
from rfid_reader_driver.reader_node import ReaderNode
from rfid_ros.testing import stop_spinning, wait_while_spinning
from rfid_sim.physical_reader import family, rician_db_samples
from wmr_sim.wmr_sim_node import WmrSimNode

EPC = 'E28011700000020ABCDEF002'
OFFSET_DBM = 12.0
RTF = 3.0
READ_PERIOD = 0.2
WALL_TIMEOUT = 420.0
NAMESPACE = '/t_guided_calibration_serial'
TAG_DISTANCE = 3.5
PLAN = range_table_for_levels(DEFAULT_LEVELS).plan
# Two headings each side, near the beam's half-power angle and beyond it: with 0 and +-1 rad
# only, the width's fit is biased (+9 +- 7 deg on this reader, ROS-free, 300 seeds); these
# four give +1 +- 5 deg, the worst of 300 seeds 17 deg.
HEADINGS = (-0.5, 0.5, -1.0, 1.0)


class PanUnit(Node):
    """Answers every antenna command with the commanded angle and remembers it."""

    def __init__(self, context) -> None:
        super().__init__('pan_unit', namespace=NAMESPACE, context=context)
        self._lock = threading.Lock()
        self._angle = 0.0
        self._state = self.create_publisher(Float64, 'rfid/antenna/state', 10)
        self.create_subscription(Float64, 'rfid/antenna/command', self._on_command, 10)

    def _on_command(self, msg: Float64) -> None:
        with self._lock:
            self._angle = float(msg.data)
        self._state.publish(Float64(data=msg.data))

    @property
    def angle(self) -> float:
        with self._lock:
            return self._angle


def test_the_guided_calibration_recovers_an_emulated_physical_reader(context, tmp_path,
                                                                     fast_thread_switching):
    reader_truth = family('typical', PLAN, power_offset_dbm=OFFSET_DBM)(
        np.random.default_rng(3))
    sim = WmrSimNode(namespace=NAMESPACE, context=context, parameter_overrides=_params(
        real_time_factor=RTF, odom_linear_stddev=0.005, odom_angular_stddev=0.005, seed=4))
    pan = PanUnit(context)

    def antenna_pose():
        p = sim.robot.true_pose
        return (p.x, p.y, p.yaw + pan.angle)

    tags = PhysicalTags(reader_truth, (TAG_DISTANCE, 0.0), EPC, OFFSET_DBM, antenna_pose,
                        seed=5)
    out = tmp_path / 'cal.yaml'
    with M100Emulator(tags, max_power_dbm=26.0, hardware='M100 26dBm V1.0') as emulator:
        reader = ReaderNode(namespace=NAMESPACE, context=context, parameter_overrides=_params(
            use_sim_time=True, backend='serial', **{'serial.port': emulator.path},
            target_epc=EPC, **{'serial.power_offset_dbm': OFFSET_DBM}, pointing='pan',
            read_period=READ_PERIOD, scan_when_still=True))
        calibration = GuidedCalibrationNode(
            namespace=NAMESPACE, context=context, parameter_overrides=_params(
                use_sim_time=True, output=str(out), tag_distance=TAG_DISTANCE,
                closest=0.15, n_stations=8, headings=list(HEADINGS), pointing='pan',
                window=15.0, scan_timeout=60.0))
        nodes = [sim, pan, reader, calibration,
                 MotionExecutor(namespace=NAMESPACE, context=context,
                                parameter_overrides=_params(use_sim_time=True,
                                                            **on_simulated_clock(RTF)))]
        executor = MultiThreadedExecutor(num_threads=4, context=context)
        for n in nodes:
            executor.add_node(n)
        try:
            wait_while_spinning(executor, lambda: calibration.exit_code is not None,
                                WALL_TIMEOUT)
            assert calibration.exit_code == 0, calibration.message
            # every scan of the procedure was used, every read at a power of the plan
            assert calibration.scans_used == gc.Procedure(
                TAG_DISTANCE, closest=0.15, n_stations=8, headings=HEADINGS).n_scans()
            assert tags.unknown == 0
            # the robot drove toward the tag and stopped at the last station, short of it
            p = sim.robot.true_pose
            assert math.hypot(TAG_DISTANCE - p.x, p.y) > 0.1
        finally:
            stop_spinning(executor)
            for n in nodes:
                n.destroy_node()
    fit = gc.load_calibration(out)
    # The reader node reads with serial.attempts (3) inventory rounds, each a fresh fade: a
    # read finds the tag if one round does, so its one-half point is where a round finds it
    # with 1 - 0.5^(1/3): the fade's 0.5^(1/3) quantile of margin. The calibration measures
    # the reader as the node reads.
    med = float(np.quantile(rician_db_samples(reader_truth.k_factor, 100_000,
                                              np.random.default_rng(0)), 0.5 ** (1.0 / 3.0)))
    truth = []
    for tx in reader_truth.tx_dbm:
        budget = (tx + reader_truth.antenna_gain_dbic + reader_truth.link_db
                  - reader_truth.tag_sensitivity_dbm + med)
        truth.append(reader_truth._range_for_loss(budget, reader_truth.exponent))
    rel = np.asarray(fit.ranges_m) / np.asarray(truth) - 1.0
    # A short procedure (8 stations, 4 headings, 32 scans): the reads at one station share the
    # fade of the tag's position, so 8 stations are about 8 draws of it, and which draws the
    # emulator makes depends on the reads' timing (scans aborted while the base moved,
    # inventory rounds). The same procedure ROS-free on this reader, 300 seeds: the worst
    # level off by 47 % (99th percentile 44 %), the mean of the levels by 21 %, the width by
    # 17 deg. Bounds: each level within 50 %, their mean within 25 %, the width within 20 deg
    # (the ROS-free test's 80 scans: 30 %, 15 % and 15 deg).
    assert np.all(np.abs(rel) < 0.50), rel
    assert abs(float(np.mean(rel))) < 0.25, rel
    assert abs(math.degrees(fit.hpbw - reader_truth.hpbw)) < 20.0
    assert math.isfinite(fit.rssi_offset_db)
    # the robot file takes it: every node gets the fitted read ranges
    robot = yaml.safe_load(open(_template()).read())
    robot['robot']['calibration_file'] = str(out)
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump(robot))
    specs = {s.name: s for s in hardware_system(str(path))}
    for name in ('rfid_reader', 'rfid_localizer', 'rfid_planner'):
        assert specs[name].parameters['sensor.ranges'] == [round(r, 4) for r in fit.ranges_m]


def _template() -> str:
    from pathlib import Path
    return str(Path(__file__).resolve().parents[1] / 'rfid_bringup' / 'config' / 'robot.yaml')
