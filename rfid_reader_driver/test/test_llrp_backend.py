"""The LLRP backend against a reader that is not ours: llrpkit's LLRPEmulator on a socket,
answering as the simulated reader's physics says, through a proxy that drops, silences and
corrupts the link. Waits are bounded waits on a condition, never timed assertions (the
link figures are printed by scripts/bench_llrp_link.py)."""

import math
import struct
import threading
import time

from llrp_rig import Loop, PhysicsEmulator, Proxy
import pytest

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import RangeTableModel
from rfid_reader_driver.backend import ReadStatus
from rfid_reader_driver.llrp_backend import LlrpBackend, LlrpSettings
from rfid_reader_driver.protocols import llrp
from rfid_reader_driver.sim_backend import SimBackend
from rfid_ros.testing import wait_until

EPC = 'E28011606000020663A1B2C3'
OFFSET = 18.0  # the plan's 3 .. 12 dB at 21 .. 30 dBm, inside the emulator's 10 .. 30
MODEL = RangeTableModel()
PORTS = {a: i + 1 for i, a in enumerate(MODEL.plan.angles)}
TAG = (1.4, -0.6)


def physics(pose: Pose2D):
    """The simulated reader's answer for (port, dBm) with the robot at ``pose``."""
    sim = SimBackend(MODEL, *TAG, EPC, lambda: pose, seed=3)
    angle_of = {p: a for a, p in PORTS.items()}

    def answer(port: int, dbm: float) -> tuple[bool, float]:
        result = sim.read(dbm - OFFSET, angle_of[port])
        assert result.status == ReadStatus.OK, result.error
        return result.found, result.rssi if result.found else -90.0
    return answer


@pytest.fixture
def rig():
    loop = Loop()
    emu = PhysicsEmulator(EPC, physics(Pose2D(0.0, 0.0, 0.0)))
    loop.run(emu.start())
    proxy = Proxy(emu.port)
    made = []

    def backend(**kwargs):
        kwargs = {'ports': PORTS, 'keepalive_interval': 0.1, 'link_timeout': 0.6,
                  'timeout': 0.5, 'backoff_initial': 0.05, 'backoff_max': 0.2, **kwargs}
        b = LlrpBackend('127.0.0.1', proxy.port, power_offset_dbm=OFFSET, **kwargs)
        made.append(b)
        return b
    yield loop, emu, proxy, backend
    for b in made:
        b.close()
    proxy.close()
    loop.run(emu.stop())
    loop.close()


def scan(b: LlrpBackend):
    return {(i, a): b.read(i, a) for a in MODEL.plan.angles for i in MODEL.plan.intensities_db}


def test_a_scan_through_the_emulator_is_the_physics_scan_with_every_reader_field(rig):
    _, emu, _, backend = rig
    b = backend()
    assert b.health().connected
    assert 'Impinj' in b.health().hardware and b.health().antennas == 4
    expected = MODEL.expected_code(*TAG)  # the robot at the origin, heading 0
    reads = scan(b)
    for (i, a), r in reads.items():
        ii, ia = MODEL.plan.intensities_db.index(i), MODEL.plan.angles.index(a)
        assert r.status == ReadStatus.OK, r.error
        assert r.found == bool(expected[ii, ia]), (i, a)
        assert r.antenna_port == PORTS[a]
        assert r.tx_power_dbm == OFFSET + i
        if r.found:
            assert r.epc == EPC and math.isfinite(r.rssi)
            assert 0.0 <= r.phase < math.tau and math.isfinite(r.doppler_hz)
            assert 1 <= r.channel <= 50
            assert r.frequency_hz == 902.75e6 + 0.5e6 * (r.channel - 1)
            assert abs(r.reader_time - time.time()) < 5.0
        else:
            assert math.isnan(r.phase) and r.channel == 0
    assert any(r.found for r in reads.values()) and not all(r.found for r in reads.values())
    assert emu.starts == len(reads)


def test_keepalives_are_acknowledged(rig):
    _, emu, _, backend = rig
    b = backend()
    assert wait_until(lambda: emu.keepalive_acks >= 3, timeout=10.0)
    assert b.health().counters['keepalives'] >= 3 and b.health().connected


def test_a_power_the_reader_has_not_is_a_failed_read_not_a_not_found(rig):
    b = rig[3]()
    r = b.read(3.5, 0.0)  # 21.5 dBm: the emulator's table has whole dB only
    assert r.status == ReadStatus.FAILED and 'transmit power' in r.error
    r = b.read(3.0, 0.3)
    assert r.status == ReadStatus.FAILED and 'no antenna port' in r.error


def test_a_dropped_connection_fails_reads_then_reading_resumes_on_its_own(rig):
    _, _, proxy, backend = rig
    b = backend()
    assert b.read(12.0, 0.0).status == ReadStatus.OK
    proxy.refuse = True
    proxy.cut()
    assert wait_until(lambda: not b.health().connected, timeout=10.0)
    r = b.read(12.0, 0.0)
    assert r.status == ReadStatus.FAILED and not r.found and 'not connected' in r.error
    assert b.health().counters['disconnects'] == 1
    proxy.refuse = False
    assert wait_until(lambda: b.health().connected, timeout=10.0)
    assert b.read(12.0, 0.0).status == ReadStatus.OK
    assert proxy.connections >= 2


def test_a_reader_that_goes_silent_is_a_dead_link(rig):
    _, _, proxy, backend = rig
    b = backend()
    first = proxy.connections
    proxy.silent = True
    r = b.read(12.0, 0.0)  # its START_ROSPEC goes unanswered
    assert r.status == ReadStatus.FAILED and not r.found
    assert wait_until(lambda: not b.health().connected or proxy.connections > first,
                      timeout=10.0)
    c = b.health().counters
    assert c['request_timeouts'] + c['link_timeouts'] >= 1
    proxy.silent = False
    assert wait_until(lambda: b.health().connected, timeout=10.0)
    assert b.read(12.0, 0.0).status == ReadStatus.OK


def test_silence_between_reads_is_noticed_by_the_keepalive_watch(rig):
    _, _, proxy, backend = rig
    b = backend()
    proxy.silent = True
    assert wait_until(lambda: b.health().counters['link_timeouts'] >= 1, timeout=10.0)
    assert 'no message from the reader' in b.health().last_error or b.health().connected


def test_unframeable_bytes_drop_the_link_and_it_comes_back(rig):
    _, _, proxy, backend = rig
    b = backend()
    proxy.inject(struct.pack('!HII', 0x0400 | llrp.RO_ACCESS_REPORT, 3, 0))
    assert wait_until(lambda: b.health().counters['malformed'] >= 1, timeout=10.0)
    assert wait_until(lambda: b.health().counters['connects'] >= 2 and b.health().connected,
                      timeout=10.0)
    assert b.read(12.0, 0.0).status == ReadStatus.OK


def test_an_unreadable_tag_report_during_a_read_fails_the_read(rig):
    _, emu, proxy, backend = rig
    b = backend(target_epc='AAAA', dwell=1.0)  # a tag never seen: the read dwells
    bad = llrp.message(llrp.RO_ACCESS_REPORT, llrp.tlv(
        llrp.P_TAG_REPORT_DATA, b'', bytes([0x80 | llrp.TV_ANTENNA_ID]) + b'\x00\x01'))
    before = emu.starts

    def inject():
        wait_until(lambda: emu.starts > before, timeout=5.0)
        proxy.inject(bad)
    t = threading.Thread(target=inject)
    t.start()
    r = b.read(12.0, 0.0)
    t.join()
    assert r.status == ReadStatus.FAILED and 'tag report unreadable' in r.error
    assert b.health().connected  # one bad message, not a broken stream


def test_no_reader_at_all_is_not_connected_and_every_read_fails():
    b = LlrpBackend('127.0.0.1', 9, connect_wait=0.2, backoff_initial=0.05, backoff_max=0.1)
    try:
        assert not b.health().connected
        r = b.read(12.0, 0.0)
        assert r.status == ReadStatus.FAILED and 'not connected' in r.error
    finally:
        b.close()


@pytest.mark.parametrize('kwargs, message', [
    ({'ports': (1, 2), 'port_angles': (0.0,)}, 'as long'),
    ({'ports': (1, 1), 'port_angles': (0.0, 1.0)}, 'twice'),
    ({'link_timeout': 0.4, 'keepalive_interval': 0.5}, 'longer'),
    ({'dwell': 0.0}, 'dwell'),
])
def test_settings_are_refused_with_the_reason(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LlrpSettings(**kwargs)


@pytest.mark.parametrize('name, value', [('dwell', 20.0), ('dwell', 0.0),
                                         ('power_tolerance_db', 0.0), ('timeout', 100.0)])
def test_the_backend_refuses_what_the_node_refuses(name, value):
    # A library user and the node's llrp.* parameters meet the same limits.
    with pytest.raises(ValueError, match=name):
        LlrpSettings(**{name: value})
    with pytest.raises(ValueError, match=name):
        LlrpBackend('127.0.0.1', 9, **{name: value})


def test_settings_find_the_angles_no_port_is_mounted_at():
    s = LlrpSettings(ports=(1, 2), port_angles=(-math.pi / 4, 0.0))
    assert s.missing_angles(MODEL.plan.angles) == [MODEL.plan.angles[2]]
