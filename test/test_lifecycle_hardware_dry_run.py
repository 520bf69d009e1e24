"""The hardware profile's dry run as processes: the serial reader (on the M100 pty emulator),
the localizer and the planner started from the robot file template, on wall time with no
/clock, scan and plan.

The motion executor (package rfid_motion) is left out: it is built elsewhere; this test is
the odometry of a base standing still and the watcher of cmd_motion.
"""

from __future__ import annotations

import os
from pathlib import Path

from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
import yaml

from rfid_bringup.bringup import System
from rfid_bringup.system import HARDWARE_START_ORDER, hardware_system
from rfid_interfaces.msg import MotionCommand, RfidRead, TargetEstimate
from rfid_reader_driver.emulator import M100Emulator, static_tags, StaticTag
from rfid_ros.testing import spin_until

TEMPLATE = Path(__file__).resolve().parents[1] / 'rfid_bringup' / 'config' / 'robot.yaml'
EPC = 'E28011700000020ABCDEF001'
TIMEOUT = 90.0


class Base(Node):
    """Odometry of a base that stands still; records what the system publishes."""

    def __init__(self, context) -> None:
        super().__init__('still_base', context=context)
        self.reads: list[RfidRead] = []
        self.estimates: list[TargetEstimate] = []
        self.commands: list[MotionCommand] = []
        self.clocks: list[Clock] = []
        self._odom = self.create_publisher(Odometry, '/robot/odom', 10)
        self.create_timer(0.05, self._tick)
        self.create_subscription(RfidRead, '/rfid/reads', self.reads.append, 100)
        self.create_subscription(TargetEstimate, '/rfid/estimate', self.estimates.append, 10)
        self.create_subscription(MotionCommand, '/cmd_motion', self.commands.append, 10)
        self.create_subscription(Clock, '/clock', self.clocks.append, 10)

    def _tick(self) -> None:
        msg = Odometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_link'
        msg.pose.pose.orientation.w = 1.0
        self._odom.publish(msg)


def test_a_dry_run_scans_and_plans_on_wall_time(context, tmp_path):
    data = yaml.safe_load(TEMPLATE.read_text())
    data['robot'].update(cmd_vel_topic='/robot/cmd_vel', odom_topic='/robot/odom')
    # The target answers from 14 dBm on (intensity 6 dB and up) at every angle.
    tags = static_tags([StaticTag(EPC, -52.0, 14.0)])
    with M100Emulator(tags, max_power_dbm=26.0, hardware='M100 26dBm V1.0') as emulator:
        data['rfid_reader']['ros__parameters'].update(
            {'serial.port': emulator.path, 'target_epc': EPC})
        config = tmp_path / 'robot.yaml'
        config.write_text(yaml.safe_dump(data))
        specs = [s for s in hardware_system(str(config)) if s.name != 'motion_executor']
        base = Base(context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(base)
        try:
            with System(specs, log_dir=tmp_path / 'logs', env=dict(os.environ)) as system:
                for name in HARDWARE_START_ORDER:
                    if name != 'motion_executor':
                        system.start(name)
                # The window, and the estimate it was planned from: the two come on
                # topics of their own, so either may reach this node first.
                assert spin_until(executor, lambda: any(
                    c.mode == MotionCommand.MOVE for c in base.commands) and any(
                    e.found for e in base.estimates), TIMEOUT), \
                    f'no window planned from an estimate; see {tmp_path / "logs"}'
                assert all(system.alive().values())
        finally:
            executor.shutdown()
            base.destroy_node()
    found = [r for r in base.reads if r.found]
    assert found and all(r.epc == EPC for r in found)
    assert any(e.found for e in base.estimates)
    # Wall time: the reads are stamped now, not from a simulated clock; and none exists.
    assert all(r.header.stamp.sec > 1_000_000_000 for r in base.reads)
    assert not base.clocks
