"""reader_node: scans the tag over every (antenna angle, intensity) pair and publishes each
read on ``rfid/reads``. The backend (simulated or serial) answers the reads."""

from __future__ import annotations

import math
import sys

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node

from rfid_core.kinematics import Pose2D
from rfid_core.ros.health import ERROR, Health, OK, WARN
from rfid_core.ros.main import run_node
from rfid_core.ros.params import Param, ParameterError, Parameters
from rfid_core.ros.sensor_params import check_sensor, sensor_model_from, SENSOR_PARAMS
from rfid_interfaces.msg import RfidRead
from rfid_reader_driver.backend import ReaderBackend, ReadResult, ReadStatus
from rfid_reader_driver.scanner import ReadSlot, Scanner
from rfid_reader_driver.sim_backend import SimBackend

PARAMS = (
    Param('backend', 'sim', 'Reader backend: sim (sensor model) or serial (M100/QM100 reader).',
          choices=('sim', 'serial'), read_only=True),
    Param('frame_id', 'base_link', 'Frame of the reads (the robot base).'),
    Param('read_period', 0.1, 'Time per read (s).', 0.001, 10.0),
    Param('scan_when_still', True,
          'Start scans only while odometry says the robot stands still; abort on motion.'),
    Param('still_speed', 0.005, 'Below this speed (m/s and rad/s) the robot stands still.',
          0.0, 1.0),
    Param('tag_epc', 'E28011606000020663A1B2C3', 'sim: EPC of the simulated tag (hex).'),
    Param('tag_x', 1.2, 'sim: x of the tag in the world frame (m).', -1e4, 1e4),
    Param('tag_y', -1.5, 'sim: y of the tag in the world frame (m).', -1e4, 1e4),
    Param('seed', 0, 'sim: seed of the read outcomes.', 0, 2**31 - 1),
) + SENSOR_PARAMS


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class ReaderNode(Node):
    """Sequences scans and publishes one RfidRead per read."""

    def __init__(self, backend: ReaderBackend | None = None, **kwargs) -> None:
        super().__init__('rfid_reader', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=check_sensor)
        p = self.params
        model = sensor_model_from(p.values)
        self.scanner = Scanner(model.plan)
        self._true_pose: Pose2D | None = None
        self._odom_seen = False
        self._still = False
        self.backend = backend or self._make_backend(model)
        self.health = Health(self, 'reader', p['backend'], status=self._status,
                             extra=self._extra)
        self._pub = self.create_publisher(RfidRead, 'rfid/reads', 50)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        if p['backend'] == 'sim':
            self.create_subscription(PoseStamped, 'ground_truth/pose', self._on_truth, 10)
        self._timer = self.create_timer(p['read_period'], self._tick)

    def _make_backend(self, model) -> ReaderBackend:
        p = self.params
        if p['backend'] == 'sim':
            return SimBackend(model, p['tag_x'], p['tag_y'], p['tag_epc'],
                              lambda: self._true_pose, seed=p['seed'])
        raise ParameterError('backend serial is not available in this build')

    def _status(self) -> tuple[bytes, str]:
        h = self.backend.health()
        if not h.connected:
            return ERROR, f'reader not connected: {h.last_error}'
        if self.health.counters.get('failed_reads', 0):
            return WARN, 'some reads failed'
        return OK, 'scanning' if self.scanner.in_scan else 'waiting for the robot to stand still'

    def _extra(self) -> dict[str, object]:
        h = self.backend.health()
        out: dict[str, object] = {'connected': h.connected, 'hardware': h.hardware}
        out.update({f'backend.{k}': v for k, v in h.counters.items()})
        if h.last_error:
            out['backend.last_error'] = h.last_error
        return out

    def _on_truth(self, msg: PoseStamped) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        values = (p.x, p.y, q.x, q.y, q.z, q.w)
        if not all(math.isfinite(v) for v in values):
            self.health.problem('bad_truth', 'non-finite ground-truth pose ignored')
            return
        self._true_pose = Pose2D(p.x, p.y, _yaw(q))

    def _on_odom(self, msg: Odometry) -> None:
        t = msg.twist.twist
        speeds = (t.linear.x, t.linear.y, t.angular.z)
        if not all(math.isfinite(v) for v in speeds):
            self.health.problem('bad_odom', 'non-finite odometry twist ignored')
            return
        self._odom_seen = True
        limit = self.params['still_speed']
        self._still = all(abs(v) <= limit for v in speeds)

    def _may_scan(self) -> bool:
        if not self.backend.health().connected:
            return False
        if not self.params['scan_when_still']:
            return True
        return self._odom_seen and self._still

    def _tick(self) -> None:
        if not self.scanner.in_scan:
            if not self._may_scan():
                return
            self.scanner.start()
        elif not self._may_scan():
            why = ('reader disconnected' if not self.backend.health().connected
                   else 'robot moved during the scan')
            for slot in self.scanner.abort():
                self._publish(slot, ReadResult.failed(why))
            self.health.problem('aborted_scans', f'scan aborted: {why}')
            return
        slot = self.scanner.next_read()
        if slot is None:
            return
        try:
            result = self.backend.read(slot.intensity_db, slot.angle)
        except Exception as err:
            result = ReadResult.failed(f'backend error: {err}')
        self._publish(slot, result)
        if slot.index == slot.count - 1:
            self.health.count('scans')

    def _publish(self, slot: ReadSlot, result: ReadResult) -> None:
        msg = RfidRead()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.params['frame_id']
        msg.scan_id = slot.scan_id
        msg.index = slot.index
        msg.count = slot.count
        msg.intensity_db = float(slot.intensity_db)
        msg.angle = float(slot.angle)
        ok = result.status == ReadStatus.OK
        msg.status = RfidRead.STATUS_OK if ok else RfidRead.STATUS_FAILED
        msg.found = bool(result.found) and result.status == ReadStatus.OK
        msg.epc = result.epc if msg.found else ''
        msg.rssi = float(result.rssi) if msg.found else math.nan
        msg.error = result.error
        self.health.count('reads')
        if msg.status == RfidRead.STATUS_FAILED:
            self.health.problem('failed_reads', f'read failed: {result.error}')
        self._pub.publish(msg)

    def destroy_node(self) -> None:
        self.backend.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_reader_driver reader_node`."""
    return run_node(ReaderNode, 'reader_node', args)


if __name__ == '__main__':
    sys.exit(main())
