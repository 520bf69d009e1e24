"""ReaderNode with the LLRP backend against llrpkit's emulator: pointing ports reads each scan
angle on the port mounted there, with no motion, and every read carries the reader's fields;
the parameters that cannot work are refused with the reason. Bounded spins only."""

from __future__ import annotations

import math
import os

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from llrp_rig import Loop, PhysicsEmulator, Proxy
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rfid_interfaces.msg import MotionCommand, RfidRead
from rfid_reader_driver.reader_node import check_params, PARAMS, ReaderNode
from rfid_ros.testing import private_context, spin_until

EPC = 'E28011606000020663A1B2C3'
ANGLES = (-math.pi / 4.0, 0.0, math.pi / 4.0)
OFFSET = 18.0
DEFAULTS = {p.name: p.default for p in PARAMS}


def answer(port: int, dbm: float) -> tuple[bool, float]:
    # The tag ahead (port 2) from 24 dBm on; nothing on the side ports.
    return port == 2 and dbm >= 24.0, -55.0


@pytest.fixture
def emulator():
    loop = Loop()
    emu = PhysicsEmulator(EPC, answer)
    loop.run(emu.start())
    yield emu
    loop.run(emu.stop())
    loop.close()


def test_pointing_ports_scans_every_angle_on_its_port_without_moving(emulator):
    with private_context() as ctx:
        ns = f'/llrp_test_{os.getpid()}'
        values = {'backend': 'llrp', 'llrp.host': '127.0.0.1', 'llrp.port': emulator.port,
                  'llrp.ports': [3, 2, 1], 'llrp.port_angles': list(ANGLES),
                  'llrp.power_offset_dbm': OFFSET, 'pointing': 'ports', 'sensor.levels': 0,
                  'scan_when_still': False, 'read_period': 0.02, 'target_epc': EPC}
        listener = Node('listener', namespace=ns, context=ctx)
        reads: list[RfidRead] = []
        commands: list[MotionCommand] = []
        listener.create_subscription(RfidRead, 'rfid/reads', reads.append, 100)
        listener.create_subscription(MotionCommand, 'cmd_motion', commands.append, 10)
        reader = ReaderNode(namespace=ns, context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()])
        executor = SingleThreadedExecutor(context=ctx)
        for n in (listener, reader):
            executor.add_node(n)
        try:
            assert reader.lifecycle_state == 'active'
            assert spin_until(executor, lambda: len(reads) >= 12, timeout=20.0)
            scan = [r for r in reads if r.scan_id == reads[0].scan_id]
            assert len(scan) == 12
            assert all(r.status == RfidRead.STATUS_OK for r in scan), [r.error for r in scan]
            for r in scan:
                port = {ANGLES[0]: 3, ANGLES[1]: 2, ANGLES[2]: 1}[
                    min(ANGLES, key=lambda a: abs(a - r.angle))]
                assert r.antenna_port == port
                assert r.tx_power_dbm == pytest.approx(OFFSET + r.intensity_db)
                assert r.found == (port == 2 and OFFSET + r.intensity_db >= 24.0)
                flags = RfidRead.REPORTED_ANTENNA_PORT | RfidRead.REPORTED_TX_POWER
                if r.found:
                    flags |= (RfidRead.REPORTED_PHASE | RfidRead.REPORTED_CHANNEL
                              | RfidRead.REPORTED_FREQUENCY | RfidRead.REPORTED_DOPPLER
                              | RfidRead.REPORTED_READER_STAMP)
                    assert 0.0 <= r.phase < math.tau and r.channel >= 1
                assert r.reported == flags
            assert commands == []  # nothing turned the robot
        finally:
            executor.shutdown()
            reader.destroy_node()
            listener.destroy_node()


def test_a_lost_link_is_an_error_on_diagnostics_its_reads_fail_and_scans_resume(emulator):
    proxy = Proxy(emulator.port)
    with private_context() as ctx:
        ns = f'/llrp_diag_{os.getpid()}'
        values = {'backend': 'llrp', 'llrp.host': '127.0.0.1', 'llrp.port': proxy.port,
                  'llrp.power_offset_dbm': OFFSET, 'sensor.levels': 0,
                  'scan_when_still': False, 'read_period': 0.02, 'target_epc': EPC}
        listener = Node('listener', namespace=ns, context=ctx)
        reads: list[RfidRead] = []
        statuses: list[DiagnosticStatus] = []
        listener.create_subscription(RfidRead, 'rfid/reads', reads.append, 100)
        reader = ReaderNode(namespace=ns, context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()])
        listener.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda m: statuses.extend(s for s in m.status if ns.strip('/') in s.name), 10)
        executor = SingleThreadedExecutor(context=ctx)
        for n in (listener, reader):
            executor.add_node(n)
        try:
            assert spin_until(executor, lambda: len(reads) >= 12, timeout=20.0)
            proxy.refuse = True
            proxy.cut()
            assert spin_until(executor, lambda: any(
                s.level == DiagnosticStatus.ERROR and 'not connected' in s.message
                for s in statuses), timeout=20.0)
            # A read the lost link cut short failed; none of them was taken for "not found".
            cut = [r for r in reads if r.status == RfidRead.STATUS_FAILED]
            assert all(not r.found for r in cut)
            n = len(reads)
            proxy.refuse = False
            assert spin_until(executor, lambda: any(
                r.status == RfidRead.STATUS_OK for r in reads[n:]), timeout=20.0)
            assert spin_until(executor, lambda: statuses[-1].level == DiagnosticStatus.OK,
                              timeout=20.0)
        finally:
            executor.shutdown()
            reader.destroy_node()
            listener.destroy_node()
            proxy.close()


@pytest.mark.parametrize('overrides, reason', [
    ({'backend': 'llrp'}, 'llrp.host must not be empty'),
    ({'backend': 'llrp', 'llrp.host': 'r', 'pointing': 'ports'}, 'no antenna port mounted'),
    ({'backend': 'llrp', 'llrp.host': 'r', 'llrp.ports': [1, 2],
      'llrp.port_angles': [0.0, 0.5]}, 'use pointing ports'),
    ({'backend': 'serial', 'pointing': 'ports'}, 'several antenna ports'),
    ({'backend': 'llrp', 'llrp.host': 'r', 'llrp.ports': [1, 2]}, 'as long'),
])
def test_llrp_parameters_that_cannot_work_are_refused(overrides, reason):
    problem = check_params({**DEFAULTS, 'sensor.levels': 0, **overrides})
    assert problem is not None and reason in problem


def test_ports_on_the_plan_angles_are_accepted():
    assert check_params({**DEFAULTS, 'sensor.levels': 0, 'backend': 'llrp', 'llrp.host': 'r',
                         'pointing': 'ports', 'llrp.ports': [1, 2, 3],
                         'llrp.port_angles': list(ANGLES)}) is None
