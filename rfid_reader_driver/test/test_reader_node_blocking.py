"""A serial read that waits for a slow reader holds up none of the node's other callbacks:
odometry, /diagnostics and the lifecycle services run while it is outstanding, and the core
still gets every event (after the read). The pty emulator answers each inventory late
(``inventory_s``). One SingleThreadedExecutor, as ``ros2 run`` spins the node; bounded waits."""

from __future__ import annotations

from collections.abc import Iterator
import math
import os

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rfid_interfaces.msg import RfidRead
from rfid_reader_driver.core_worker import CoreWorker
from rfid_reader_driver.emulator import M100Emulator, static_tags, StaticTag
from rfid_reader_driver.reader_node import ReaderNode
from rfid_ros.testing import private_context, spin_until

TARGET = 'E28011700000020ABCDEF001'
SLOW = 1.5  # s the emulated reader takes for each inventory round before it answers


class WatchedReader(ReaderNode):
    """Counts the odometry and diagnostics its callbacks handle while a read is outstanding."""

    def __init__(self, **kwargs) -> None:
        self.odom_during_read = 0
        self.odom_total = 0
        super().__init__(**kwargs)

    def read_outstanding(self) -> bool:
        if self.core is None:
            return False
        c = self.core.backend.health().counters
        return c['reads'] > c['reads_found'] + c['reads_failed']

    def on_odom(self, msg: Odometry) -> None:
        self.odom_total += 1
        if self.read_outstanding():
            self.odom_during_read += 1
        super().on_odom(msg)


@pytest.fixture
def rig() -> Iterator[tuple]:
    tags = static_tags([StaticTag(TARGET, -52.0, 0.0)])
    with private_context() as ctx, M100Emulator(tags, inventory_s=SLOW) as emu:
        ns = f'/blocking_test_{os.getpid()}'
        values = {'backend': 'serial', 'serial.port': emu.pty_path, 'scan_when_still': False,
                  'read_period': 0.02, 'serial.timeout': SLOW + 1.0, 'serial.attempts': 1,
                  'target_epc': TARGET, 'sensor.levels': 0, 'serial.power_offset_dbm': 8.0}
        reader = WatchedReader(namespace=ns, context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()])
        other = Node('base_and_listener', namespace=ns, context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        for node in (reader, other):
            executor.add_node(node)
        try:
            yield reader, other, executor, emu
        finally:
            executor.shutdown()
            reader.destroy_node()
            other.destroy_node()


def test_odometry_diagnostics_and_lifecycle_run_while_a_read_waits(rig):
    reader, other, executor, emu = rig
    assert isinstance(reader.core, CoreWorker)
    odom_pub = other.create_publisher(Odometry, 'odom', 10)
    other.create_timer(0.02, lambda: odom_pub.publish(Odometry()))
    reads: list[RfidRead] = []
    other.create_subscription(RfidRead, 'rfid/reads', reads.append, 10)
    diagnostics_during_read: list[DiagnosticArray] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        if reader.read_outstanding() and any('reader' in s.name for s in msg.status):
            diagnostics_during_read.append(msg)
    other.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    get_state = other.create_client(GetState, 'rfid_reader/get_state')
    assert spin_until(executor, get_state.service_is_ready, 10.0)

    # A read goes out; the reader answers SLOW s later. Meanwhile the node's callbacks run.
    assert spin_until(executor, reader.read_outstanding, 10.0)
    assert spin_until(executor, lambda: reader.odom_during_read >= 20, 10.0), \
        f'{reader.odom_during_read} odometry messages handled during a read'
    assert spin_until(executor, lambda: len(diagnostics_during_read) >= 1, 10.0)
    if not reader.read_outstanding():  # the first read ended: wait for the next one
        assert spin_until(executor, reader.read_outstanding, 10.0)
    future = get_state.call_async(GetState.Request())
    assert spin_until(executor, future.done, 10.0)
    assert future.result().current_state.label == 'active'
    assert reader.read_outstanding(), 'the lifecycle service waited for the read'

    # The reads themselves still arrive, one a SLOW period, found.
    assert spin_until(executor, lambda: len(reads) >= 2, 10.0)
    assert all(r.status == RfidRead.STATUS_OK and r.found and r.epc == TARGET for r in reads)
    assert math.isclose(reads[0].intensity_db, 3.0)


def test_deactivate_during_a_read_waits_for_it_and_ends_the_scan(rig):
    reader, other, executor, emu = rig
    reads: list[RfidRead] = []
    other.create_subscription(RfidRead, 'rfid/reads', reads.append, 100)
    change = other.create_client(ChangeState, 'rfid_reader/change_state')
    assert spin_until(executor, change.service_is_ready, 10.0)
    assert spin_until(executor, reader.read_outstanding, 10.0)
    request = ChangeState.Request()
    request.transition.id = Transition.TRANSITION_DEACTIVATE
    future = change.call_async(request)
    assert spin_until(executor, future.done, 3 * SLOW + 5.0)
    assert future.result().success and reader.lifecycle_state == 'inactive'
    assert not reader.read_outstanding() and not reader.core.busy
    # The read that was outstanding came back OK; the rest of the scan is failed.
    assert spin_until(executor, lambda: any(r.status == RfidRead.STATUS_FAILED for r in reads),
                      5.0)
    assert reads[0].status == RfidRead.STATUS_OK
    assert all(r.error == 'the reader stopped scanning' for r in reads[1:])
