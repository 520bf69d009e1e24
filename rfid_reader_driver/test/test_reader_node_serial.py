"""ReaderNode with the serial backend against the pty emulator, and antenna pointing (pan).

Nodes run on a SingleThreadedExecutor with a private Context; every wait is a bounded spin
until a condition holds.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Iterator
import math
import os
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

from rfid_interfaces.msg import RfidRead
from rfid_reader_driver.emulator import M100Emulator, static_tags, StaticTag
from rfid_reader_driver.reader_node import ReaderNode

TARGET = 'E28011700000020ABCDEF001'
OTHER = 'E28011700000020ABCDEF999'
OFFSET_DBM = 8.0
THRESHOLD_DBM = 14.0  # the target answers from intensity 6 dB on (8 + 6 dBm)
ANGLES = (-math.pi / 4.0, 0.0, math.pi / 4.0)


def expected_found(intensity_db: float) -> bool:
    return OFFSET_DBM + intensity_db >= THRESHOLD_DBM


@pytest.fixture
def ctx() -> Iterator[object]:
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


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
        node.create_subscription(RfidRead, 'rfid/reads', self._on_read, 100)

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


def spin_until(executor: SingleThreadedExecutor, condition: Callable[[], bool],
               timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=0.02)
    return condition()


class Rig:
    """A reader node, a listener and an executor; torn down by :meth:`close`."""

    _count = 0

    def __init__(self, ctx, port: str, **overrides) -> None:
        values = {'backend': 'serial', 'serial.port': port, 'scan_when_still': False,
                  'read_period': 0.02, 'serial.timeout': 0.15, 'target_epc': TARGET,
                  'serial.power_offset_dbm': OFFSET_DBM, **overrides}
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
