"""The robot file drives a robot: the template with only the port, the EPC and the base's
topics set, run as a user runs it (``scripts/robot_bringup.py --config ... --drive``), closes
the loop through the serial reader and base pointing on a base like a Jazzy TurtleBot 4.

The test is that base and the reader's tag: a differential drive (:mod:`wmr_sim.diff_drive`,
stepped on the wall clock) that takes only ``geometry_msgs/TwistStamped`` on its cmd_vel,
stops on a 0.5 s command timeout, publishes odometry best effort, 0.17 m in radius; and the
M100 pty emulator answering as the sensor model says a tag at the target would, from the
base's true pose with the antenna fixed ahead. Real time, no simulated clock.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
import subprocess
import sys
import threading
import time

from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
import yaml

from rfid_core.equivalent_models import rssi_model_for
from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import DEFAULT_LEVELS, range_table_for_levels
from rfid_interfaces.msg import MotionCommand
from rfid_reader_driver.emulator import M100Emulator
from rfid_ros import convert
from wmr_sim.diff_drive import DiffDriveBase, DriveLimits

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / 'rfid_bringup' / 'config' / 'robot.yaml'
SCRIPT = ROOT / 'scripts' / 'robot_bringup.py'
EPC = 'E28011700000020ABCDEF001'
TAG = (1.3, -0.5)  # m, in the base's odometry frame (it starts at the origin facing +x)
RADIUS = 0.17  # m: a TurtleBot 4
CMD_VEL, ODOM = '/rf_base/cmd_vel', '/rf_base/odom'
OFFSET_DBM = 12.0  # the template's serial.power_offset_dbm
WALL_TIMEOUT = 400.0  # s: an approach of a few windows with base-pointed scans takes ~2 min


class FixedAntennaTag:
    """``tags_for`` of the emulator: the sensor model at the base's true pose, the antenna
    fixed ahead (the base turns it)."""

    def __init__(self, base: TurtleBase) -> None:
        self.model = range_table_for_levels(DEFAULT_LEVELS)  # the nodes' default plan
        self.rssi = rssi_model_for(self.model)
        self.base = base
        self.ahead = int(np.argmin(np.abs(np.asarray(self.model.plan.angles))))
        self.unknown = 0

    def __call__(self, power_dbm: float) -> list[tuple[str, float]]:
        levels = self.model.plan.intensities_db
        i = next((k for k, v in enumerate(levels)
                  if math.isclose(v, power_dbm - OFFSET_DBM, abs_tol=1e-6)), None)
        if i is None:
            self.unknown += 1
            return []
        x, y = self.base.truth.to_local(*TAG)
        if self.model.p_found(x, y)[i, self.ahead] < 0.5:
            return []
        return [(EPC, float(np.rint(self.rssi.predicted_dbm(x, y)[i, self.ahead])))]


class TurtleBase(Node):
    """A TwistStamped-only differential drive on the wall clock; records its true path and
    the planner's outcome."""

    def __init__(self, context) -> None:
        super().__init__('turtle_base', context=context)
        self.robot = DiffDriveBase(DriveLimits(wheel_separation=0.235, max_wheel_speed=0.3,
                                               max_wheel_accel=1.0, cmd_timeout=0.5))
        self._lock = threading.Lock()
        self.path: list[Pose2D] = [self.robot.true_pose]
        self.arrived_at: float | None = None
        self.outcomes: list[int] = []
        self.velocity_commands = 0
        self._last = time.monotonic()
        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self._odom = self.create_publisher(Odometry, ODOM, best_effort)
        self.create_subscription(TwistStamped, CMD_VEL, self._on_cmd, 10)
        self.create_subscription(MotionCommand, '/cmd_motion', self._on_motion, 10)
        self.create_timer(0.05, self._step)

    @property
    def truth(self) -> Pose2D:
        with self._lock:
            return self.robot.true_pose

    def _on_cmd(self, msg: TwistStamped) -> None:
        with self._lock:
            self.robot.cmd_vel(msg.twist.linear.x, msg.twist.angular.z, time.monotonic())
        self.velocity_commands += 1

    def _on_motion(self, msg: MotionCommand) -> None:
        if msg.mode == MotionCommand.STOP and msg.outcome != MotionCommand.OUTCOME_HOLD:
            self.outcomes.append(msg.outcome)
            if msg.outcome == MotionCommand.OUTCOME_ARRIVED and self.arrived_at is None:
                self.arrived_at = time.monotonic()

    def _step(self) -> None:
        now = time.monotonic()
        with self._lock:
            self.robot.step(now, min(now - self._last, 0.5))
            self.path.append(self.robot.true_pose)
            pose, v, w = self.robot.odom_pose, self.robot.linear_velocity, \
                self.robot.angular_velocity
        self._last = now
        odom = Odometry()
        odom.header.stamp = self.get_clock().now().to_msg()
        odom.header.frame_id, odom.child_frame_id = 'odom', 'base_link'
        odom.pose.pose = convert.pose(pose)
        odom.twist.twist.linear.x, odom.twist.twist.angular.z = v, w
        self._odom.publish(odom)


def _robot_file(tmp_path: Path, port: str) -> Path:
    data = yaml.safe_load(TEMPLATE.read_text())
    # Only what a user must set: the base's topics, the robot's body, the port and the tag
    # (the executor finds from the graph that the base takes TwistStamped).
    data['robot'].update(cmd_vel_topic=CMD_VEL, odom_topic=ODOM, footprint_radius=RADIUS)
    data['rfid_reader']['ros__parameters'].update({'serial.port': port, 'target_epc': EPC})
    path = tmp_path / 'my_robot.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_template_robot_file_drives_a_turtlebot_like_base_to_the_tag(context, tmp_path):
    base = TurtleBase(context)
    tag = FixedAntennaTag(base)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(base)
    with M100Emulator(tag, max_power_dbm=26.0, hardware='M100 26dBm V1.0') as emulator:
        config = _robot_file(tmp_path, emulator.path)
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        started = time.monotonic()
        with open(tmp_path / 'runner.log', 'w') as log:
            run = subprocess.Popen(
                [sys.executable, str(SCRIPT), '--config', str(config), '--drive', '--out',
                 str(tmp_path / 'out')], stdout=log, stderr=subprocess.STDOUT, env=env)
            try:
                deadline = started + WALL_TIMEOUT
                while run.poll() is None and time.monotonic() < deadline:
                    executor.spin_once(timeout_sec=0.05)
            finally:
                if run.poll() is None:
                    run.terminate()
                    run.wait(timeout=30.0)
                executor.shutdown()
                base.destroy_node()
    output = (tmp_path / 'runner.log').read_text()
    assert run.returncode == 0, f'the approach did not arrive:\n{output[-3000:]}'
    # (the planner's STOP on its way out follows)
    assert base.arrived_at is not None and base.outcomes[0] == MotionCommand.OUTCOME_ARRIVED
    print(f'from --drive to arrival: {base.arrived_at - started:.1f} s of wall clock')
    eps = yaml.safe_load(TEMPLATE.read_text())['rfid_planner']['ros__parameters']['eps']
    ranges = [math.hypot(TAG[0] - p.x, TAG[1] - p.y) for p in base.path]
    # Arrived: the robot's front within eps of the tag; and its body never touched it.
    print(f'final range {ranges[-1]:.3f} m, closest {min(ranges):.3f} m (radius {RADIUS} m)')
    assert ranges[-1] - RADIUS <= eps, ranges[-1]
    assert min(ranges) > RADIUS, min(ranges)
    # It drove (and turned to scan) through TwistStamped alone, on the scan plan's powers.
    assert base.velocity_commands > 0 and tag.unknown == 0
    assert '[plan] turn' in output and 'STOP ARRIVED' in output
