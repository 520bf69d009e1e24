"""reader_node: scans the tag over every (antenna angle, intensity) pair and publishes each
read on ``rfid/reads``. The backend (simulated or serial) answers the reads.

With ``pointing: pan`` the node points the antenna before the reads of each angle: it
publishes the angle on ``rfid/antenna/command`` and holds the reads until
``rfid/antenna/state`` reports it (within ``pan_tolerance``), or fails the rest of the scan
after ``pan_timeout``. With ``pointing: none`` the antenna is fixed and the angles are only
labels of the reads.

With ``pointing: base`` the antenna is fixed on the robot and the robot itself turns: before
the reads of each angle the node publishes a heading-only MOVE on ``cmd_motion`` (distance 0,
duration ``base_turn_duration``) and holds the reads until odometry shows the robot standing
still within ``pan_tolerance`` of the scan's original heading plus the angle (or fails the
rest of the scan after ``pan_timeout``). After the last read it turns the robot back to the
original heading and only then publishes that read, so a complete scan always ends with the
robot where the scan's frame is: the reads' angles are in that original base frame, the
localizer takes the pose at the scan's end, and the planner's next command starts from it.

How base pointing shares the base with the planner: both command ``cmd_motion``, and a base
runs the newest command. The reader therefore turns the robot only while the planner is
waiting for a scan: a scan starts only while the robot stands still and after the end of the
last MOVE window another node commanded (the planner ignores scans that started before its
window ended anyway), and not within ``base_scan_pause`` of the end of the previous scan, the
time the planner has to answer that scan with its next window; nobody else commands during a
scan, since the planner plans only from a complete scan. A MOVE or STOP from anyone else
during a base-pointed scan aborts it (its remaining reads fail) without turning back: the
other node owns the base then. Base pointing needs ``scan_when_still``. Once the planner
has stopped (arrived, or the tag was not found), the reader keeps scanning and so keeps
turning the robot in place, never translating it; stop the reader where that is unwanted."""

from __future__ import annotations

from collections.abc import Mapping
import math
import sys
import time
from typing import Any

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

from rfid_core.kinematics import Pose2D, yaw_from_quaternion
from rfid_interfaces.msg import MotionCommand, RfidRead
from rfid_reader_driver.backend import ReaderBackend, ReadResult, ReadStatus
from rfid_reader_driver.pointing import BasePointer, PanPointer, PointStatus, ScanRate
from rfid_reader_driver.scanner import ReadSlot, Scanner
from rfid_reader_driver.serial_backend import normalise_epc, SerialBackend, SerialBackendHealth
from rfid_reader_driver.sim_backend import SimBackend
from rfid_ros.health import ERROR, Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Param, ParameterError, Parameters
from rfid_ros.qos import liveliness_qos
from rfid_ros.sensor_params import check_sensor, sensor_model_from, SENSOR_PARAMS

# Reconnect probes of a lost serial reader (s), as SerialBackend's default backoff.
_PROBE_FIRST = 0.5
_PROBE_MAX = 30.0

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
    Param('target_epc', '',
          'EPC (hex) of the tag to find; empty = any tag. Reads of other tags are not found.',
          read_only=True),
    Param('serial.port', '/dev/ttyUSB0', 'serial: device path or pyserial URL of the reader.',
          read_only=True),
    Param('serial.baudrate', 115200, 'serial: line speed (baud).', 1200, 4000000,
          read_only=True),
    Param('serial.attempts', 3,
          'serial: clean inventory rounds without the target before a read is "not found".',
          1, 100, read_only=True),
    Param('serial.power_offset_dbm', 8.0,
          'serial: transmit power (dBm) at relative intensity 0 dB (dBm = offset + intensity).',
          -100.0, 100.0, read_only=True),
    Param('serial.max_power_dbm', 0.0,
          'serial: transmit power ceiling (dBm); 0 = learn it from the hardware version of the '
          'module (20 dBm when unknown).', 0.0, 655.35, read_only=True),
    Param('serial.timeout', 0.3, 'serial: time to wait for an answer of the reader (s).',
          0.001, 60.0, read_only=True),
    Param('pointing', 'none',
          'Antenna pointing: none (fixed antenna), pan (command rfid/antenna/command and '
          'wait for rfid/antenna/state before the reads of each angle) or base (turn the '
          'robot in place to each angle through cmd_motion, confirmed by odom, and back).',
          choices=('none', 'pan', 'base'), read_only=True),
    Param('pan_tolerance', 0.02,
          'pan/base: antenna state (pan) or odometry yaw (base) within this of the wanted '
          'angle counts as there (rad).', 1e-4, math.pi),
    Param('pan_timeout', 5.0,
          'pan/base: time to reach an angle before the rest of the scan fails (s).',
          0.01, 600.0),
    Param('base_turn_duration', 5.0,
          'base: duration of the heading-only MOVE commands that turn the robot (s).',
          0.01, 600.0),
    Param('base_scan_pause', 2.0,
          'base: after a scan, time the planner has to command the base before the next '
          'scan turns the robot (s).', 0.0, 600.0),
    Param('liveliness_lease', 0.5,
          'base: liveliness lease offered on cmd_motion (AUTOMATIC, s of wall clock); '
          'shorter than the lease the base requests. 0: none offered.', 0.0, 3600.0,
          read_only=True),
) + SENSOR_PARAMS


def check_params(values: Mapping[str, Any]) -> str | None:
    """Cross-field check: why the parameter set is refused, or None."""
    try:
        normalise_epc(values['target_epc'])
    except ValueError as err:
        return f'target_epc: {err}'
    if values['backend'] == 'serial' and not values['serial.port'].strip():
        return 'serial.port must not be empty with backend serial'
    if values['pointing'] == 'base' and not values['scan_when_still']:
        return 'pointing base needs scan_when_still (the robot turns only while still)'
    return check_sensor(values)


def _yaw(q) -> float:
    return yaw_from_quaternion(q.x, q.y, q.z, q.w)


class ReaderNode(Node):
    """Sequences scans and publishes one RfidRead per read."""

    def __init__(self, backend: ReaderBackend | None = None, **kwargs) -> None:
        super().__init__('rfid_reader', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=check_params)
        p = self.params
        model = sensor_model_from(p.values)
        self.scanner = Scanner(model.plan)
        self._true_pose: Pose2D | None = None
        self._odom_seen = False
        self._still = False
        self._target = normalise_epc(p['target_epc'])
        self._pending: ReadSlot | None = None
        self._last_angle: float | None = None
        self._pointer: PanPointer | None = None
        self._base: BasePointer | None = None
        self._held: tuple[ReadSlot, ReadResult] | None = None
        self._foreign_until = -math.inf
        self._foreign_in_scan = ''
        self._own_stamps: list[tuple[int, int]] = []
        self._waiting_antenna = False
        self._rate = ScanRate()
        self._probe_delay, self._next_probe = _PROBE_FIRST, 0.0
        self.backend = backend or self._make_backend(model)
        self.health = Health(self, 'reader', p['backend'], status=self._status,
                             extra=self._extra)
        self._pub = self.create_publisher(RfidRead, 'rfid/reads', 50)
        self.create_subscription(Odometry, 'odom', self._on_odom, 10)
        if p['backend'] == 'sim':
            self.create_subscription(PoseStamped, 'ground_truth/pose', self._on_truth, 10)
        if p['pointing'] == 'pan':
            self._pointer = PanPointer(p['pan_tolerance'], p['pan_timeout'])
            self._pan_pub = self.create_publisher(Float64, 'rfid/antenna/command', 10)
            self.create_subscription(Float64, 'rfid/antenna/state', self._on_antenna, 10)
        elif p['pointing'] == 'base':
            self._base = BasePointer(p['pan_tolerance'], p['pan_timeout'])
            self._pointer = self._base
            reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            self._cmd_pub = self.create_publisher(MotionCommand, 'cmd_motion',
                                                  liveliness_qos(p['liveliness_lease']))
            self.create_subscription(MotionCommand, 'cmd_motion', self._on_command, reliable)
        self._timer = self.create_timer(p['read_period'], self._tick)

    def _make_backend(self, model) -> ReaderBackend:
        p = self.params
        if p['backend'] == 'sim':
            return SimBackend(model, p['tag_x'], p['tag_y'], p['tag_epc'],
                              self._antenna_pose, seed=p['seed'])
        max_power = p['serial.max_power_dbm']
        try:
            return SerialBackend(
                p['serial.port'], baudrate=p['serial.baudrate'], target_epc=self._target,
                attempts=p['serial.attempts'], intensity_to_dbm=p['serial.power_offset_dbm'],
                timeout=p['serial.timeout'], max_power_dbm=max_power if max_power > 0 else None)
        except ValueError as err:
            raise ParameterError(f'serial: {err}') from None

    def _status(self) -> tuple[bytes, str]:
        h = self.backend.health()
        if not h.connected:
            return ERROR, f'reader not connected: {h.last_error}'
        if self.health.counters.get('failed_reads', 0):
            return WARN, 'some reads failed'
        if self._in_scan and self._waiting_antenna:
            return OK, 'turning the robot' if self._base is not None \
                else 'waiting for the antenna'
        return OK, 'scanning' if self._in_scan else 'waiting for the robot to stand still'

    def _extra(self) -> dict[str, object]:
        h = self.backend.health()
        out: dict[str, object] = {'connected': h.connected, 'hardware': h.hardware}
        if isinstance(h, SerialBackendHealth):
            out.update(min_power_dbm=h.min_power_dbm, max_power_dbm=h.max_power_dbm,
                       power_dbm=h.power_dbm)
        out['scans_per_minute'] = self._rate.per_minute(self._now())
        if self._base is not None:
            out['base.origin'] = self._base.origin
            out['base.target'] = self._base.target
            out['base.yaw'] = self._base.yaw
        elif self._pointer is not None:
            out['antenna.target'] = self._pointer.target
            out['antenna.state'] = self._pointer.last_state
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

    def _antenna_pose(self) -> Pose2D | None:
        """The true pose the simulated antenna reads from: with base pointing, the robot's
        position with the heading the scan began at (the reads' angles are in that frame)."""
        pose = self._true_pose
        base = self._base
        if pose is None or base is None or base.origin is None or base.yaw is None:
            return pose
        turned = math.remainder(base.yaw - base.origin, math.tau)
        return Pose2D(pose.x, pose.y, math.remainder(pose.yaw - turned, math.tau))

    def _on_command(self, msg: MotionCommand) -> None:
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if stamp in self._own_stamps:
            self._own_stamps.remove(stamp)
            return
        if msg.mode == MotionCommand.MOVE:
            if not math.isfinite(msg.duration) or msg.duration <= 0.0:
                self.health.problem('bad_commands', 'cmd_motion MOVE with a bad duration')
                return
            end = stamp[0] + stamp[1] * 1e-9 + msg.duration
            self._foreign_until = max(self._foreign_until, end)
        if self._in_scan:
            self._foreign_in_scan = 'STOP' if msg.mode == MotionCommand.STOP else 'MOVE'

    def _turn(self, heading: float | None) -> None:
        """Publish a heading-only MOVE (none when ``heading`` is None)."""
        if heading is None:
            return
        cmd = MotionCommand()
        cmd.header.stamp = self.get_clock().now().to_msg()
        cmd.header.frame_id = self.params['frame_id']
        cmd.mode = MotionCommand.MOVE
        cmd.heading = float(max(-math.pi, min(math.pi, heading)))
        cmd.distance = 0.0
        cmd.duration = float(self.params['base_turn_duration'])
        cmd.scan_id = self.scanner.scan_id or 0
        self._own_stamps = self._own_stamps[-7:] + [(cmd.header.stamp.sec,
                                                     cmd.header.stamp.nanosec)]
        self.health.count('base_turns')
        self._cmd_pub.publish(cmd)

    def _on_antenna(self, msg: Float64) -> None:
        if not self._pointer.on_state(msg.data):
            self.health.problem('bad_antenna_state', 'non-finite antenna state ignored')

    def _on_odom(self, msg: Odometry) -> None:
        t = msg.twist.twist
        speeds = (t.linear.x, t.linear.y, t.angular.z)
        if not all(math.isfinite(v) for v in speeds):
            self.health.problem('bad_odom', 'non-finite odometry twist ignored')
            return
        limit = self.params['still_speed']
        still = all(abs(v) <= limit for v in speeds)
        if self._base is not None and not self._base.on_odom(_yaw(msg.pose.pose.orientation),
                                                             still):
            self.health.problem('bad_odom', 'non-finite odometry pose ignored')
            return
        self._odom_seen = True
        self._still = still

    def _may_scan(self) -> bool:
        if not self.backend.health().connected:
            return False
        if not self.params['scan_when_still']:
            return True
        return self._odom_seen and self._still

    @property
    def _in_scan(self) -> bool:
        return self._pending is not None or self.scanner.in_scan or self._held is not None

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _abort(self, why: str, counter: str) -> None:
        """Publish the rest of the scan in progress as failed reads."""
        rest = ([self._pending] if self._pending is not None else []) + self.scanner.abort()
        if self._held is not None:
            rest.append(self._held[0])
        self._pending = None
        self._held = None
        self._last_angle = None
        self._waiting_antenna = False
        if self._base is not None and not self._foreign_in_scan and self._base.turned_away():
            # Best effort: leave the robot facing the way it did, as the planner expects,
            # and start no scan before that turn is over.
            self._turn(self._base.finish(self._now()))
            self._hold_scans(self.params['base_turn_duration'])
        self._foreign_in_scan = ''
        if self._pointer is not None:
            self._pointer.reset()
        for slot in rest:
            self._publish(slot, ReadResult.failed(why))
        self.health.problem(counter, f'scan aborted: {why}')

    def _probe(self) -> None:
        """Give a lost serial reader its chance to reconnect.

        SerialBackend reopens the device only within a read (and not before its backoff
        has passed), so while it is lost the node makes reads it does not publish.
        """
        if not isinstance(self.backend, SerialBackend) or self.backend.health().connected:
            self._probe_delay, self._next_probe = _PROBE_FIRST, 0.0
            return
        now = time.monotonic()
        if now < self._next_probe:
            return
        # Probes follow the backend's own backoff, so each one is a real reconnect attempt.
        self._next_probe = now + self._probe_delay
        self._probe_delay = min(2.0 * self._probe_delay, _PROBE_MAX)
        plan = self.scanner.plan
        try:
            self.backend.read(plan.intensities_db[0], plan.angles[0])
        except Exception as err:
            self.health.problem('probe_errors', f'reconnect probe failed: {err}')

    def _scan_broken(self) -> str:
        """Why the scan in progress must be aborted, or ''."""
        if not self.backend.health().connected:
            return 'reader disconnected'
        if self._base is None:
            return '' if self._may_scan() else 'robot moved during the scan'
        if self._foreign_in_scan:
            return f'another node commanded the base ({self._foreign_in_scan})'
        # While turning, motion is expected; once at an angle, the robot must stay there.
        return 'robot moved during the scan' if self._base.disturbed() else ''

    def _may_start(self) -> bool:
        if not self._may_scan():
            return False
        if self._base is None:
            return True
        # Only while the planner waits for a scan: its last window is over.
        if self._now() < self._foreign_until:
            return False
        return self._base.begin()

    def _tick(self) -> None:
        if not self._in_scan:
            if not self._may_start():
                self._probe()
                return
            self._foreign_in_scan = ''
            self.scanner.start()
        else:
            why = self._scan_broken()
            if why:
                self._abort(why, 'aborted_scans')
                return
        if self._held is not None:
            self._finish_base_scan()
            return
        if self._pending is None:
            self._pending = self.scanner.next_read()
            if self._pending is None:
                return
            slot = self._pending
            new_angle = slot.index == 0 or self._last_angle != slot.angle
            self._last_angle = slot.angle
            if self._pointer is not None and new_angle:
                if self._base is not None:
                    self._turn(self._base.command(slot.angle, self._now()))
                else:
                    self._pointer.command(slot.angle, self._now())
                    self._pan_pub.publish(Float64(data=float(slot.angle)))
        slot = self._pending
        if self._pointer is not None:
            self._pointer.tolerance = self.params['pan_tolerance']
            self._pointer.timeout = self.params['pan_timeout']
            status = self._pointer.check(self._now())
            self._waiting_antenna = status == PointStatus.WAIT
            if status == PointStatus.WAIT:
                return
            if status == PointStatus.TIMED_OUT:
                what = 'robot' if self._base is not None else 'antenna'
                self._abort(f'{what} did not reach {slot.angle:.4f} rad within '
                            f'{self._pointer.timeout:g} s',
                            'base_timeouts' if self._base is not None else 'pan_timeouts')
                return
        self._pending = None
        try:
            result = self.backend.read(slot.intensity_db, slot.angle)
        except Exception as err:
            result = ReadResult.failed(f'backend error: {err}')
        if self._target and result.status == ReadStatus.OK and result.found \
                and not self._is_target(result.epc):
            result = ReadResult(ReadStatus.OK, False)
        if self._base is not None and slot.index == slot.count - 1:
            # The scan ends with the robot back at its original heading.
            self._held = (slot, result)
            self._turn(self._base.finish(self._now()))
            self._finish_base_scan()
            return
        self._publish(slot, result)
        if slot.index == slot.count - 1:
            self._scan_done()

    def _scan_done(self) -> None:
        self.health.count('scans')
        self._rate.add(self._now())
        if self._base is not None:
            self._hold_scans(self.params['base_scan_pause'])

    def _hold_scans(self, seconds: float) -> None:
        """Start no base-pointed scan for ``seconds`` from now."""
        self._foreign_until = max(self._foreign_until, self._now() + seconds)

    def _finish_base_scan(self) -> None:
        """Publish the held last read once the robot is back at the scan's heading."""
        status = self._base.check(self._now())
        self._waiting_antenna = status == PointStatus.WAIT
        if status == PointStatus.WAIT:
            return
        slot, result = self._held
        self._held = None
        if status == PointStatus.TIMED_OUT:
            result = ReadResult.failed(f'robot did not turn back to its heading within '
                                       f'{self._base.timeout:g} s')
            self.health.problem('base_timeouts', result.error)
        self._base.reset()
        self._last_angle = None
        self._publish(slot, result)
        self._scan_done()

    def _is_target(self, epc: str) -> bool:
        try:
            return normalise_epc(epc) == self._target
        except ValueError:
            return False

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
