"""ReaderNode with the serial backend against the pty emulator, antenna pointing (pan, and
base: a fake base in the test answers cmd_motion with odometry) and the diagnostics.

Nodes run on a SingleThreadedExecutor with a private Context; every wait is a bounded spin
until a condition holds.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Iterator
import math
import os

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

from rfid_interfaces.msg import MotionCommand, RfidRead
from rfid_reader_driver.core_worker import CoreWorker
from rfid_reader_driver.emulator import M100Emulator, static_tags, StaticTag
from rfid_reader_driver.reader_core import Count
from rfid_reader_driver.reader_node import ReaderNode, READS_QOS
from rfid_ros import convert
from rfid_ros.params import ParameterError
from rfid_ros.testing import private_context, spin_until

OK, ERROR = DiagnosticStatus.OK, DiagnosticStatus.ERROR

TARGET = 'E28011700000020ABCDEF001'
OTHER = 'E28011700000020ABCDEF999'
OFFSET_DBM = 8.0
THRESHOLD_DBM = 14.0  # the target answers from intensity 6 dB on (8 + 6 dBm)
ANGLES = (-math.pi / 4.0, 0.0, math.pi / 4.0)


def expected_found(intensity_db: float) -> bool:
    return OFFSET_DBM + intensity_db >= THRESHOLD_DBM


@pytest.fixture
def ctx() -> Iterator[object]:
    with private_context() as context:
        yield context


@pytest.fixture
def emulator() -> Iterator[M100Emulator]:
    # OTHER answers at any power: only the target may count as found.
    tags = static_tags([StaticTag(OTHER, -60.0, 0.0), StaticTag(TARGET, -52.0, THRESHOLD_DBM)])
    with M100Emulator(tags, max_power_dbm=26.0, hardware='M100 26dBm V1.0') as emu:
        yield emu


class Collector:
    """Reads from rfid/reads, grouped by scan."""

    def __init__(self, node: Node) -> None:
        self.reads: list[RfidRead] = []
        self.scans: dict[int, dict[int, RfidRead]] = defaultdict(dict)
        # The reader keeps its last reads for a late subscriber (transient local): asked for,
        # what it published before this one matched (a loaded machine) is not lost.
        node.create_subscription(RfidRead, 'rfid/reads', self._on_read, READS_QOS)

    def _on_read(self, msg: RfidRead) -> None:
        self.reads.append(msg)
        self.scans[msg.scan_id][msg.index] = msg

    def complete(self, after: int = 0) -> list[list[RfidRead]]:
        """Scans with an id above ``after`` of which every read arrived, in index order."""
        out = []
        for scan_id in sorted(self.scans):
            reads = self.scans[scan_id]
            if scan_id <= after or not reads:
                continue
            count = next(iter(reads.values())).count
            if len(reads) == count:
                out.append([reads[i] for i in range(count)])
        return out


class Rig:
    """A reader node, a listener and an executor; torn down by :meth:`close`."""

    _count = 0

    def __init__(self, ctx, port: str, **overrides) -> None:
        # The paper's plan (sensor.levels 0: the lists as given, 3 .. 12 dB) at offset 8:
        # 11 .. 20 dBm, which any M100 sends.
        values = {'backend': 'serial', 'serial.port': port, 'scan_when_still': False,
                  'read_period': 0.02, 'serial.timeout': 0.5, 'target_epc': TARGET,
                  'sensor.levels': 0, 'serial.power_offset_dbm': OFFSET_DBM, **overrides}
        # A namespace of its own: other nodes in the ROS domain must not reach this rig.
        Rig._count += 1
        self.namespace = f'/reader_test_{os.getpid()}_{Rig._count}'
        self.listener = Node('reads_listener', namespace=self.namespace, context=ctx)
        self.collector = Collector(self.listener)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.listener)
        self.nodes = [self.listener]
        self.reader = ReaderNode(namespace=self.namespace, context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()])
        self.add(self.reader)

    def add(self, node: Node) -> None:
        self.nodes.append(node)
        self.executor.add_node(node)

    def spin_until(self, condition: Callable[[], bool], timeout: float = 10.0) -> bool:
        return spin_until(self.executor, condition, timeout)

    def close(self) -> None:
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()


@pytest.fixture
def make_rig(ctx) -> Iterator[Callable[..., Rig]]:
    rigs: list[Rig] = []

    def make(port: str, **overrides) -> Rig:
        rig = Rig(ctx, port, **overrides)
        rigs.append(rig)
        return rig
    yield make
    for rig in rigs:
        rig.close()


def stamp_ns(msg: RfidRead) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def assert_good_scan(scan: list[RfidRead]) -> None:
    assert len(scan) == 12
    assert all(r.status == RfidRead.STATUS_OK for r in scan), [r.error for r in scan]
    assert [r.found for r in scan] == [expected_found(r.intensity_db) for r in scan]
    assert sorted({r.angle for r in scan}) == pytest.approx(list(ANGLES))
    for r in scan:
        assert r.epc == (TARGET if r.found else '')
        assert math.isfinite(r.rssi) == r.found


def test_serial_scans_follow_the_emulated_power_threshold(make_rig, emulator):
    rig = make_rig(emulator.path)
    assert rig.spin_until(lambda: len(rig.collector.complete()) >= 2), 'no complete scans'
    for scan in rig.collector.complete()[:2]:
        assert_good_scan(scan)
        # Each intensity is read at each angle: not found at 3 dB, found above.
        assert sum(r.found for r in scan) == 9
    health = rig.reader.backend.health()
    assert health.connected and health.hardware == 'M100 26dBm V1.0'
    assert emulator.power_dbm <= 26.0


def test_a_disconnect_mid_scan_fails_the_rest_and_scans_resume(make_rig, emulator):
    rig = make_rig(emulator.path)
    col = rig.collector
    assert rig.spin_until(lambda: len(col.complete()) >= 1)
    first_id = col.complete()[-1][0].scan_id
    # Lose the device a few reads into a scan after the complete one.
    assert rig.spin_until(lambda: len(col.scans.get(first_id + 1, {})) >= 5)
    broken_id = first_id + 1
    # Reads still in flight were made before the disconnect: tell them apart by their stamp.
    lost_at = rig.reader.get_clock().now().nanoseconds
    emulator.disconnect()
    assert rig.spin_until(lambda: len(col.scans[broken_id]) == 12), 'scan not finished'
    after = [r for r in col.scans[broken_id].values() if stamp_ns(r) > lost_at]
    assert after, 'the disconnect came after the scan'
    assert all(r.status == RfidRead.STATUS_FAILED and not r.found for r in after)
    assert all(r.error for r in after)
    assert not rig.reader.backend.health().connected
    # While lost, the node tries to reconnect but starts no scan.
    assert rig.spin_until(
        lambda: rig.reader.backend.health().counters['connect_failures'] >= 1)
    assert all(r.scan_id <= broken_id for r in col.reads)
    emulator.reconnect()
    assert rig.spin_until(lambda: len(col.complete(after=broken_id)) >= 1, 15.0), \
        'no complete scan after the reconnect'
    assert_good_scan(col.complete(after=broken_id)[0])
    assert rig.reader.backend.health().counters['reconnects'] >= 1


class FakeAntenna:
    """A pan unit under test control: records commands, publishes states when told."""

    def __init__(self, node: Node, answer: Callable[[float], float | None] | None) -> None:
        self.commands: list[float] = []
        self._answer = answer
        self._pub = node.create_publisher(Float64, 'rfid/antenna/state', 10)
        node.create_subscription(Float64, 'rfid/antenna/command', self._on_command, 10)

    def _on_command(self, msg: Float64) -> None:
        self.commands.append(msg.data)
        if self._answer is not None:
            state = self._answer(msg.data)
            if state is not None:
                self.publish(state)

    def publish(self, angle: float) -> None:
        self._pub.publish(Float64(data=angle))


def _point_once(rig: Rig, antenna: FakeAntenna) -> float:
    """Wait for a command, check the reads wait for it, answer it; returns its angle."""
    col, counters = rig.collector, rig.reader.health.counters
    n_cmd = len(antenna.commands)
    assert rig.spin_until(lambda: len(antenna.commands) > n_cmd), 'no antenna command'
    angle = antenna.commands[-1]
    seen = len(col.reads)
    # A non-finite state is counted and ignored: the reads keep waiting.
    bad = counters['bad_antenna_state']
    antenna.publish(math.nan)
    assert rig.spin_until(lambda: counters['bad_antenna_state'] > bad)
    assert not rig.spin_until(lambda: len(col.reads) > seen, 0.2)
    antenna.publish(angle + 0.01)  # within tolerance
    assert rig.spin_until(lambda: any(
        r.status == RfidRead.STATUS_OK and r.angle == pytest.approx(angle)
        for r in col.reads[seen:]))
    return angle


def test_pan_holds_the_reads_until_the_antenna_reports_the_angle(make_rig, emulator, ctx):
    rig = make_rig(emulator.path, pointing='pan', pan_timeout=3.0, pan_tolerance=0.02)
    node = Node('fake_pan', namespace=rig.namespace, context=ctx)
    rig.add(node)
    antenna = FakeAntenna(node, answer=None)
    col = rig.collector
    answered = [_point_once(rig, antenna) for _ in ANGLES]
    assert answered == pytest.approx(list(ANGLES))
    scan_id = col.reads[-1].scan_id
    assert rig.spin_until(lambda: len(col.scans[scan_id]) == 12)
    assert_good_scan([col.scans[scan_id][i] for i in range(12)])


@pytest.mark.parametrize('answer', [
    None,                            # the antenna never reports
    lambda angle: angle + 0.2,       # it reports, but not the commanded angle
], ids=['silent', 'wrong_angle'])
def test_pan_timeout_fails_the_rest_of_the_scan(make_rig, emulator, ctx, answer):
    rig = make_rig(emulator.path, pointing='pan', pan_timeout=0.3, pan_tolerance=0.02)
    node = Node('fake_pan', namespace=rig.namespace, context=ctx)
    rig.add(node)
    antenna = FakeAntenna(node, answer)
    col = rig.collector
    assert rig.spin_until(lambda: len(col.complete()) >= 1 and antenna.commands)
    scan = col.complete()[0]
    assert all(r.status == RfidRead.STATUS_FAILED and not r.found for r in scan)
    assert all('antenna' in r.error for r in scan)
    assert rig.reader.health.counters['pan_timeouts'] >= 1
    # Every scan starts by pointing at its first angle and never gets further.
    assert set(antenna.commands) == {ANGLES[0]}


ORIGIN = 0.3
TURN_DURATION = 2.5


class FakeBase:
    """A base that turns at once on a MOVE (when ``obey``) and reports odometry."""

    def __init__(self, node: Node, yaw: float, obey: bool = True) -> None:
        self.node = node
        self.yaw = yaw
        self.obey = obey
        self.commands: list[MotionCommand] = []
        self.received_at: list[float] = []  # node-clock seconds each command arrived
        self._odom = node.create_publisher(Odometry, 'odom', 10)
        self._cmd = node.create_publisher(MotionCommand, 'cmd_motion', 10)
        node.create_subscription(MotionCommand, 'cmd_motion', self._on_command, 10)
        self.publish()

    def _on_command(self, msg: MotionCommand) -> None:
        self.commands.append(msg)
        self.received_at.append(self.node.get_clock().now().nanoseconds * 1e-9)
        if self.obey and msg.mode == MotionCommand.MOVE and msg.distance == 0.0:
            self.yaw = math.remainder(self.yaw + msg.heading, math.tau)
        self.publish()

    def publish(self, moving: bool = False) -> None:
        odom = Odometry()
        odom.header.stamp = self.node.get_clock().now().to_msg()
        odom.pose.pose.orientation.z = math.sin(self.yaw / 2.0)
        odom.pose.pose.orientation.w = math.cos(self.yaw / 2.0)
        odom.twist.twist.angular.z = 0.5 if moving else 0.0
        self._odom.publish(odom)

    def command_as_planner(self) -> None:
        cmd = MotionCommand()
        cmd.header.stamp = self.node.get_clock().now().to_msg()
        cmd.mode = MotionCommand.MOVE
        cmd.heading, cmd.distance, cmd.duration = 0.1, 0.5, 10.0
        self._cmd.publish(cmd)


def base_rig(make_rig, emulator, ctx, obey: bool = True, **overrides) -> tuple[Rig, FakeBase]:
    values = {'pointing': 'base', 'scan_when_still': True, 'pan_timeout': 1.0,
              'base_turn_duration': TURN_DURATION, 'base_scan_pause': 0.0, **overrides}
    rig = make_rig(emulator.path, **values)
    node = Node('fake_base', namespace=rig.namespace, context=ctx)
    rig.add(node)
    return rig, FakeBase(node, ORIGIN, obey)


def test_base_turns_to_each_angle_and_back_then_publishes_the_last_read(
        make_rig, emulator, ctx):
    rig, base = base_rig(make_rig, emulator, ctx)
    col = rig.collector
    assert rig.spin_until(lambda: len(col.complete()) >= 1), 'no complete scan'
    scan = col.complete()[0]
    assert_good_scan(scan)  # the angles are the scan's, in the original base frame
    # The turns of that scan (one before it may have been aborted, e.g. on a loaded machine).
    mine = [i for i, c in enumerate(base.commands) if c.scan_id == scan[0].scan_id]
    turns = [base.commands[i] for i in mine]
    received = [base.received_at[i] for i in mine]
    assert [c.heading for c in turns] == pytest.approx([-math.pi / 4, math.pi / 4,
                                                        math.pi / 4, -math.pi / 4])
    assert all(c.mode == MotionCommand.MOVE and c.distance == 0.0
               and c.duration == TURN_DURATION for c in turns)
    # Reads and commands are two topics, delivered in no fixed order to the base, so the
    # order is taken from the reads' stamps (when each was published) and the times the
    # base got each command (after it was sent), both on this host's clock.
    published = [convert.seconds(r.header.stamp) for r in scan]
    # Each angle's first read comes out after the base was told to turn there, and the
    # angle before's last read before it.
    for turn, first in enumerate((0, 4, 8)):
        assert published[first] > received[turn]
        if first:
            assert published[first - 1] < received[turn]
    # The robot is back at its heading before the scan's last read comes out.
    assert published[10] < received[3] < published[11]
    assert base.yaw == pytest.approx(ORIGIN)
    assert rig.reader.health.counters['base_turns'] >= 4


def test_base_timeout_fails_the_rest_of_the_scan(make_rig, emulator, ctx):
    rig, base = base_rig(make_rig, emulator, ctx, obey=False, pan_timeout=0.3)
    col = rig.collector
    assert rig.spin_until(lambda: len(col.complete()) >= 1)
    scan = col.complete()[0]
    assert all(r.status == RfidRead.STATUS_FAILED and not r.found for r in scan)
    assert all('robot did not reach' in r.error for r in scan)
    assert rig.reader.health.counters['base_timeouts'] >= 1


def test_a_planner_command_aborts_the_scan_without_turning_back(make_rig, emulator, ctx):
    rig, base = base_rig(make_rig, emulator, ctx)
    col = rig.collector
    assert rig.spin_until(lambda: len(col.reads) >= 5)
    scan_id = col.reads[0].scan_id
    sent = len(base.commands)
    base.command_as_planner()
    assert rig.spin_until(lambda: len(col.scans[scan_id]) == 12)
    assert col.scans[scan_id][11].status == RfidRead.STATUS_FAILED
    assert 'another node' in col.scans[scan_id][11].error
    assert rig.reader.health.counters['aborted_scans'] >= 1
    # No turn back, and no new scan before the planner's window is over.
    n_reads = len(col.reads)
    assert not rig.spin_until(lambda: len(col.reads) > n_reads, 0.5)
    assert len(base.commands) == sent + 1


def test_moving_robot_aborts_a_scan_between_turns(make_rig, emulator, ctx):
    rig, base = base_rig(make_rig, emulator, ctx)
    col = rig.collector
    assert rig.spin_until(lambda: len(col.reads) >= 2)
    scan_id = col.reads[0].scan_id
    base.publish(moving=True)
    assert rig.spin_until(lambda: len(col.scans[scan_id]) == 12)
    failed = [r for r in col.scans[scan_id].values() if r.status == RfidRead.STATUS_FAILED]
    assert failed and all('moved' in r.error for r in failed)


def test_a_tick_carries_out_what_the_worker_had_ready(make_rig, emulator, ctx):
    # A read ends on the worker and its notice waits behind the read timer: the timer's tick
    # asks the worker whether an executor reports (an event) before its tick, and that event
    # hands back the read's actions. They were dropped there: a scan lost a read (it never
    # completed) or a turn (the robot never reached the angle).
    rig, base = base_rig(make_rig, emulator, ctx)
    worker = rig.reader.core
    assert isinstance(worker, CoreWorker)
    assert rig.spin_until(lambda: len(rig.collector.reads) >= 1)
    # Once free, and not spinning, the worker starts no tick: it stays idle. (What it had
    # ready is handed to this call and dropped: the test wants none but its own.)
    worker.run_when_free(lambda: [], 5.0)
    assert not worker.busy
    with worker._mutex:  # the read's actions, not yet taken
        worker._ready.append(Count('ready_before_the_tick'))
    rig.reader.tick()
    assert rig.reader.health.counters['ready_before_the_tick'] == 1


def test_base_pointing_needs_scan_when_still(make_rig, emulator):
    with pytest.raises(ParameterError):
        make_rig(emulator.path, pointing='base', scan_when_still=False)


def test_diagnostics_carry_the_power_limits_and_the_scan_rate(make_rig, emulator, ctx):
    rig = make_rig(emulator.path)
    statuses = []
    rig.listener.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: statuses.extend(s for s in m.status if rig.reader.get_name() in s.name), 10)
    assert rig.spin_until(lambda: len(rig.collector.complete()) >= 2)
    n = len(statuses)
    assert rig.spin_until(lambda: len(statuses) > n, 5.0)
    values = {kv.key: kv.value for kv in statuses[-1].values}
    assert float(values['min_power_dbm']) == 0.0
    assert float(values['max_power_dbm']) == 26.0
    assert 11.0 <= float(values['power_dbm']) <= 20.0  # 8 dBm + 3..12 dB
    assert float(values['scans_per_minute']) >= 2.0


def _foreign(base: FakeBase, mode: int, stamp) -> None:
    cmd = MotionCommand()
    cmd.header.stamp = stamp
    cmd.mode = mode
    cmd.heading, cmd.distance, cmd.duration = 0.1, 0.5, 10.0
    base._cmd.publish(cmd)


@pytest.mark.parametrize('ahead', [1e6, None], ids=['1e6_s_ahead', 'sec_max'])
def test_a_move_stamped_in_the_future_does_not_stop_the_scans(make_rig, emulator, ctx, ahead):
    rig, base = base_rig(make_rig, emulator, ctx)
    col, counters = rig.collector, rig.reader.health.counters
    assert rig.spin_until(lambda: len(col.complete()) >= 1), 'no complete scan'
    now = rig.reader.get_clock().now().nanoseconds * 1e-9
    stamp = convert.stamp(now + ahead) if ahead else TimeMsg(sec=2**31 - 1, nanosec=999999999)
    _foreign(base, MotionCommand.MOVE, stamp)
    assert rig.spin_until(lambda: counters['future_commands'] >= 1)
    last = max(col.scans)
    assert rig.spin_until(lambda: len(col.complete(after=last)) >= 1), 'scans stopped'


def test_a_stop_stamped_like_the_readers_turn_aborts_the_scan(make_rig, emulator, ctx):
    """A planner STOP in the same clock tick as the reader's turn is not the reader's own."""
    rig, base = base_rig(make_rig, emulator, ctx)
    col = rig.collector
    answered = []

    def stop_with_the_same_stamp(msg: MotionCommand) -> None:
        if msg.mode == MotionCommand.MOVE and not answered and len(base.commands) >= 2:
            answered.append(msg)
            _foreign(base, MotionCommand.STOP, msg.header.stamp)
    base.node.create_subscription(MotionCommand, 'cmd_motion', stop_with_the_same_stamp, 10)
    assert rig.spin_until(lambda: answered and any(
        'another node commanded the base (STOP)' in r.error for r in col.reads)), \
        'the STOP was taken for the reader own command'


def test_reads_that_all_fail_are_an_error_on_diagnostics_until_they_recover(
        make_rig, emulator, ctx):
    rig = make_rig(emulator.path, failure_window=0.5, **{'serial.timeout': 0.1})
    statuses = []
    rig.listener.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: statuses.extend(s for s in m.status if rig.reader.get_name() in s.name), 10)
    assert rig.spin_until(lambda: len(rig.collector.complete()) >= 1)
    emulator.silent = True  # the reader answers nothing any more, yet stays plugged in
    assert rig.spin_until(lambda: any(s.level == ERROR for s in statuses), 20.0), \
        [(s.level, s.message) for s in statuses]
    error = next(s for s in statuses if s.level == ERROR)
    assert 'every read failed' in error.message and 'no answer' in error.message
    assert rig.reader.backend.health().connected
    emulator.silent = False
    n = len(statuses)
    assert rig.spin_until(lambda: any(s.level == OK for s in statuses[n:]), 30.0), \
        'no OK after the reader answers again'


# -- the scan plan's powers (sensor.levels) ----------------------------------------------------

LEVELS_OFFSET_DBM = 12.0  # the node's default: 8 levels on a 26 dBm module


def test_a_plan_the_module_cannot_send_is_refused_with_the_reason(make_rig, emulator):
    # 8 levels span -9.04 .. 12 dB: at offset 8 the lowest is -1.04 dBm, below 0.
    with pytest.raises(ParameterError, match=r'scan plan: .*-9\.04 dB maps to -1\.04 dBm'):
        make_rig(emulator.path, **{'sensor.levels': 8})
    # at offset 12 the upper levels are 21 .. 24 dBm, above a 20 dBm ceiling
    with pytest.raises(ParameterError, match=r'scan plan: .*9 dB maps to 21 dBm'):
        make_rig(emulator.path, **{'sensor.levels': 8,
                                   'serial.power_offset_dbm': LEVELS_OFFSET_DBM,
                                   'serial.max_power_dbm': 20.0})


def test_a_runtime_plan_change_the_module_cannot_send_is_refused(make_rig, emulator):
    # the paper's 4 levels at offset 8: 11 .. 20 dBm, within the 20 dBm ceiling
    rig = make_rig(emulator.path, **{'serial.max_power_dbm': 20.0})
    assert rig.spin_until(lambda: len(rig.collector.complete()) >= 1)
    result = rig.reader.set_parameters([Parameter('sensor.levels', value=8)])[0]
    assert not result.successful and 'scan plan' in result.reason, result.reason
    assert rig.reader.get_parameter('sensor.levels').value == 0
    result = rig.reader.set_parameters(
        [Parameter('sensor.intensities_db', value=[3.0, 6.0, 9.0, 12.5])])[0]
    assert not result.successful and '20.5 dBm' in result.reason, result.reason
    # a plan that fits is a plan for the next configure: refused while active, not taken
    # and left unapplied
    result = rig.reader.set_parameters(
        [Parameter('sensor.intensities_db', value=[2.0, 6.0, 9.0, 12.0])])[0]
    assert not result.successful and 'take effect at configure only' in result.reason


def test_an_eight_level_plan_reads_at_its_own_powers(make_rig, ctx):
    powers: list[float] = []

    def tags_for(power_dbm: float) -> list[tuple[str, float]]:
        powers.append(power_dbm)  # the emulator's power at each inventory round
        return [(TARGET, -50.0)] if power_dbm >= THRESHOLD_DBM else []

    with M100Emulator(tags_for, max_power_dbm=26.0, hardware='M100 26dBm V1.0') as emu:
        rig = make_rig(emu.path, **{'sensor.levels': 8,
                                    'serial.power_offset_dbm': LEVELS_OFFSET_DBM,
                                    'serial.max_power_dbm': 26.0})
        intensities = rig.reader.scanner.plan.intensities_db
        assert len(intensities) == 8
        reads = len(intensities) * len(ANGLES)
        assert rig.spin_until(lambda: len(rig.collector.complete()) >= 2), 'no complete scans'
        scan = rig.collector.complete()[0]
        assert len(scan) == reads
        assert all(r.status == RfidRead.STATUS_OK for r in scan), [r.error for r in scan]
        assert sorted({round(r.intensity_db, 2) for r in scan}) == list(intensities)
        for r in scan:
            assert r.found == (round(LEVELS_OFFSET_DBM + r.intensity_db, 2) >= THRESHOLD_DBM)
        # every level went to the module as offset + intensity, to its 0.01 dBm step
        wanted = {round(LEVELS_OFFSET_DBM + i, 2) for i in intensities}
        assert wanted == {2.96, 5.97, 8.98, 11.99, 15.0, 18.0, 21.0, 24.0}
        assert {round(p, 2) for p in powers} == wanted
        assert rig.reader.backend.health().counters.get('refused_power', 0) == 0
