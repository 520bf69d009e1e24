"""SerialBackend against the pty emulator: reads, power handling, every fault, reconnects."""

from __future__ import annotations

import math

import pytest

from rfid_reader_driver.backend import BackendHealth, ReaderBackend, ReadStatus
from rfid_reader_driver.emulator import Fault, M100Emulator, static_tags, StaticTag
from rfid_reader_driver.serial_backend import normalise_epc, SerialBackend

TARGET = 'E28011700000020ABCDEF001'
OTHER = 'E28011700000020ABCDEF999'
INTENSITIES = (3.0, 6.0, 9.0, 12.0)
ANGLES = (-math.pi / 4, 0.0, math.pi / 4)


class FakeClock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def tags_model():
    # Offset 8 dBm: intensities 3, 6, 9, 12 dB give 11, 14, 17, 20 dBm.
    return static_tags([StaticTag(OTHER, -66.0, 11.0), StaticTag(TARGET, -52.0, 14.0)])


@pytest.fixture
def emulator():
    with M100Emulator(tags_model(), max_power_dbm=26.0, hardware='M100 26dBm V1.0') as emu:
        yield emu


@pytest.fixture
def clock():
    return FakeClock()


@pytest.fixture
def make(emulator, clock):
    made = []

    def factory(path=None, **kwargs):
        kwargs.setdefault('target_epc', TARGET)
        kwargs.setdefault('timeout', 0.15)
        kwargs.setdefault('clock', clock)
        backend = SerialBackend(path or emulator.path, **kwargs)
        made.append(backend)
        return backend
    yield factory
    for backend in made:
        backend.close()


def scan(backend):
    return [backend.read(i, a) for a in ANGLES for i in INTENSITIES]


def test_is_a_reader_backend(make):
    backend: ReaderBackend = make()
    assert isinstance(backend.health(), BackendHealth)


def test_scan_follows_the_power_thresholds(make, emulator):
    backend = make()
    results = scan(backend)
    assert all(r.status == ReadStatus.OK for r in results)
    assert [r.found for r in results] == [False, True, True, True] * 3
    found = results[1]
    assert found.epc == TARGET and found.rssi == -52.0
    health = backend.health()
    assert health.connected and health.hardware == 'M100 26dBm V1.0'
    assert health.max_power_dbm == 26.0
    assert health.counters['reads'] == 12 and health.counters['reads_found'] == 9
    assert health.counters['timeouts'] == 0 and health.counters['bad_checksum'] == 0
    # A clean "not found" is made of `attempts` inventories; a hit stops at once. On a loaded
    # machine an answer can straddle the idle gap and be retried: such retries are counted.
    retried = health.counters.get('retried_exchanges', 0)
    assert emulator.stats['inventories'] == 3 * (3 + 3) + retried
    assert retried <= 2


def test_reads_carry_the_port_and_the_power_read_back_and_nothing_the_m100_lacks(make):
    backend = make()  # offset 8 dBm
    hit, miss = backend.read(12.0, 0.0), backend.read(3.0, 0.0)
    assert hit.found and not miss.found
    assert (hit.antenna_port, hit.tx_power_dbm) == (1, 20.0)
    assert (miss.antenna_port, miss.tx_power_dbm) == (1, 11.0)
    for r in (hit, miss):
        assert math.isnan(r.phase) and math.isnan(r.doppler_hz) and math.isnan(r.reader_time)
        assert r.channel == 0 and math.isnan(r.frequency_hz)


def test_empty_target_means_any_tag(make):
    backend = make(target_epc='')
    result = backend.read(3.0, 0.0)
    assert result.found and result.epc == OTHER


def test_target_epc_is_normalised(make):
    assert normalise_epc('e2 80:11-70') == 'E2801170'
    backend = make(target_epc=TARGET.lower())
    assert backend.read(12.0, 0.0).found


def test_power_is_clamped_to_the_learnt_maximum(clock, tmp_path):
    with M100Emulator(tags_model(), max_power_dbm=20.0, hardware='M100 20dBm V1.0') as emu:
        backend = SerialBackend(emu.path, target_epc=TARGET, intensity_to_dbm=15.0, clock=clock)
        try:
            result = backend.read(12.0, 0.0)  # 27 dBm asked, 20 dBm is the module's limit
            assert result.status == ReadStatus.OK and result.found
            assert emu.power_dbm == 20.0
            health = backend.health()
            assert health.max_power_dbm == 20.0 and health.counters['clamped_power'] == 1
        finally:
            backend.close()


def test_unknown_hardware_uses_the_safe_default(clock):
    with M100Emulator(tags_model(), max_power_dbm=30.0, hardware='UHF module') as emu:
        backend = SerialBackend(emu.path, intensity_to_dbm=20.0, clock=clock)
        try:
            backend.read(12.0, 0.0)
            assert emu.power_dbm == 20.0
        finally:
            backend.close()


def test_intensity_table(make, emulator):
    backend = make(intensity_to_dbm={3: 12.0, 6: 15.5})
    assert not backend.read(3.0, 0.0).found and emulator.power_dbm == 12.0
    assert backend.read(6.0, 0.0).found and emulator.power_dbm == 15.5
    missing = backend.read(9.0, 0.0)
    assert missing.status == ReadStatus.FAILED and '9' in missing.error


def test_offset_and_scale(make, emulator):
    backend = make(intensity_to_dbm=(5.0, 0.5))
    backend.read(12.0, 0.0)
    assert emulator.power_dbm == 11.0


@pytest.mark.parametrize('intensity', [float('nan'), float('inf'), 'high', None])
def test_bad_intensity_fails_the_read(make, intensity):
    result = make().read(intensity, 0.0)
    assert result.status == ReadStatus.FAILED and not result.found


def test_power_rejected_by_the_module_fails_the_read(make, emulator):
    backend = make(max_power_dbm=30.0, intensity_to_dbm=20.0)
    result = backend.read(9.0, 0.0)  # 29 dBm > the emulated 26 dBm module
    assert result.status == ReadStatus.FAILED and 'refused' in result.error
    assert backend.health().counters['refused_power'] == 1


def test_silently_refused_power_fails_the_read(make, emulator):
    emulator.refuse_power(lambda dbm: dbm == 17.0)
    backend = make()
    results = [backend.read(i, 0.0) for i in INTENSITIES]
    assert [r.status for r in results] == [
        ReadStatus.OK, ReadStatus.OK, ReadStatus.FAILED, ReadStatus.OK]
    assert 'kept' in results[2].error and not results[2].found
    health = backend.health()
    assert health.counters['refused_power'] == 1 and health.counters['reads_failed'] == 1


def test_garbage_is_skipped_and_counted(make, emulator):
    backend = make()
    emulator.inject(Fault.GARBAGE, 1000)
    assert [r.found for r in scan(backend)] == [False, True, True, True] * 3
    assert backend.health().counters['garbage_bytes'] > 0


@pytest.mark.parametrize('fault, count, counter', [
    (Fault.BAD_CHECKSUM, 1, 'bad_checksum'), (Fault.TRUNCATE, 1, 'truncated'),
    (Fault.SILENCE, 1, 'timeouts'),
    (Fault.BAD_CRC, 2, 'bad_crc'),  # both tags of one inventory round
])
def test_a_single_fault_is_retried(make, emulator, fault, count, counter):
    backend = make()
    backend.read(3.0, 0.0)
    emulator.inject(fault, count)
    result = backend.read(12.0, 0.0)
    assert result.status == ReadStatus.OK and result.found
    counters = backend.health().counters
    assert counters[counter] >= 1 and counters['retried_exchanges'] == 1


@pytest.mark.parametrize('fault', [
    Fault.BAD_CHECKSUM, Fault.TRUNCATE, Fault.SILENCE, Fault.BAD_CRC])
def test_persistent_faults_fail_never_not_found(make, emulator, fault):
    backend = make(retries=2)
    emulator.inject(fault, 1000)
    for intensity in INTENSITIES:
        # At 3 dB only the other tag answers: with a bad CRC that is no evidence either way.
        result = backend.read(intensity, 0.0)
        assert result.status == ReadStatus.FAILED and not result.found
    assert backend.health().counters['reads_failed'] == 4


def test_bad_crc_answer_is_never_taken_as_found(make, emulator):
    backend = make(retries=0)
    emulator.inject(Fault.BAD_CRC, 1000)
    result = backend.read(12.0, 0.0)
    assert result.status == ReadStatus.FAILED and 'CRC' in result.error


def test_silent_reader_times_out(make, emulator):
    emulator.silent = True
    backend = make(retries=1, timeout=0.05)
    result = backend.read(6.0, 0.0)
    assert result.status == ReadStatus.FAILED and 'no answer' in result.error
    health = backend.health()
    assert health.counters['timeouts'] >= 2
    assert 'no answer' in health.last_error
    emulator.silent = False
    # reads resume once it answers (a few tries: a 50 ms timeout on a loaded machine)
    assert any(backend.read(6.0, 0.0).found for _ in range(5))


def test_late_answer_is_discarded_not_misread(make, emulator):
    backend = make(timeout=0.1)
    emulator.delay_s = 0.2
    backend.read(3.0, 0.0)
    emulator.inject(Fault.DELAY, 1)  # the next set-power ack arrives after the timeout
    first = backend.read(12.0, 0.0)
    second = backend.read(3.0, 0.0)
    assert first.status == ReadStatus.OK and first.found
    assert second.status == ReadStatus.OK and not second.found
    assert backend.health().counters['timeouts'] >= 1


def test_device_absent_at_start_then_appears(tmp_path, clock):
    link = str(tmp_path / 'rfid')
    backend = SerialBackend(link, target_epc=TARGET, clock=clock, backoff_initial=1.0,
                            backoff_max=8.0)
    try:
        health = backend.health()
        assert not health.connected and health.counters['connect_failures'] == 1
        assert backend.read(12.0, 0.0).status == ReadStatus.FAILED
        assert backend.health().counters['connect_failures'] == 1  # still backing off
        with M100Emulator(tags_model(), link_path=link):
            clock.now += 1.0
            result = backend.read(12.0, 0.0)
            assert result.status == ReadStatus.OK and result.found
            health = backend.health()
            assert health.connected and health.counters['reconnects'] == 0
    finally:
        backend.close()


def test_backoff_doubles_up_to_the_bound(tmp_path, clock):
    backend = SerialBackend(str(tmp_path / 'absent'), clock=clock, backoff_initial=0.5,
                            backoff_max=4.0)
    gaps = []
    failures = backend.health().counters['connect_failures']
    last = clock.now
    for _ in range(400):
        clock.now += 0.25
        backend.read(6.0, 0.0)
        now_failures = backend.health().counters['connect_failures']
        if now_failures != failures:
            gaps.append(clock.now - last)
            last, failures = clock.now, now_failures
    assert gaps[:5] == [0.5, 1.0, 2.0, 4.0, 4.0]
    assert not backend.health().connected
    backend.close()


def test_lost_mid_scan_fails_remaining_reads_then_resumes(make, emulator, clock):
    backend = make(backoff_initial=2.0)
    # Each read is set power, read back, then up to 3 inventories.
    emulator.disconnect_after(12)
    results = scan(backend)
    ok = [r for r in results if r.status == ReadStatus.OK]
    assert 0 < len(ok) < 12
    first_fail = next(i for i, r in enumerate(results) if r.status == ReadStatus.FAILED)
    assert all(r.status == ReadStatus.FAILED and not r.found for r in results[first_fail:])
    assert 'device lost' in results[first_fail].error
    assert [r.found for r in results[:first_fail]] == [False, True, True, True][:first_fail]
    health = backend.health()
    assert not health.connected and health.counters['disconnects'] == 1
    emulator.reconnect()
    assert backend.read(12.0, 0.0).status == ReadStatus.FAILED  # backoff not over yet
    clock.now += 2.0
    assert [r.found for r in scan(backend)] == [False, True, True, True] * 3
    health = backend.health()
    assert health.connected and health.counters['reconnects'] == 1


def test_reconnect_failure_backs_off_again(make, emulator, clock):
    backend = make(backoff_initial=1.0)
    emulator.disconnect()
    assert backend.read(6.0, 0.0).status == ReadStatus.FAILED
    clock.now += 1.0
    assert 'not connected' in backend.read(6.0, 0.0).error
    clock.now += 1.0  # the second wait is twice as long
    assert 'next attempt' in backend.read(6.0, 0.0).error
    emulator.reconnect()
    clock.now += 1.0
    assert backend.read(6.0, 0.0).found


def test_error_stays_bounded_over_an_outage(make, emulator, clock):
    backend = make(backoff_initial=1.0, backoff_max=4.0)
    emulator.disconnect()
    first = backend.read(6.0, 0.0)
    assert first.status == ReadStatus.FAILED
    lengths = []
    for _ in range(100):
        clock.now += 0.3  # some reads wait out the backoff, some try to reopen
        result = backend.read(6.0, 0.0)
        assert result.status == ReadStatus.FAILED
        lengths.append(len(result.error))
        assert len(backend.health().last_error) <= 300
    assert max(lengths) <= 300
    # The reason is the root cause, said once: never a read's message about a read's message.
    last = backend.health().last_error
    assert last.count('not connected') <= 1 and last.count('next attempt') <= 1
    assert backend.health().counters['connect_failures'] >= 5


def test_closed_backend_fails_reads(make):
    backend = make()
    backend.close()
    result = backend.read(6.0, 0.0)
    assert result.status == ReadStatus.FAILED and 'closed' in result.error
    assert not backend.health().connected


@pytest.mark.parametrize('kwargs', [
    {'attempts': 0}, {'attempts': 1.5}, {'retries': -1}, {'timeout': 0.0},
    {'timeout': float('nan')}, {'target_epc': 'XYZ'}, {'target_epc': 5},
    {'intensity_to_dbm': {}}, {'intensity_to_dbm': {3: float('nan')}},
    {'intensity_to_dbm': (1.0, 2.0, 3.0)}, {'intensity_to_dbm': 'eight'},
    {'max_power_dbm': -5.0}, {'baudrate': 0}, {'protocol': 'unknown'},
    {'backoff_initial': 5.0, 'backoff_max': 1.0}, {'clock': 3},
])
def test_bad_settings_raise_value_error(tmp_path, kwargs):
    with pytest.raises(ValueError):
        SerialBackend(str(tmp_path / 'absent'), **kwargs)


# -- the scan plan's levels as M100 powers ---------------------------------------------------

def test_every_level_of_a_plan_maps_to_a_valid_power_or_is_refused_with_a_reason():
    from rfid_core.sensor_model import level_set
    from rfid_reader_driver.serial_backend import level_powers, power_plan_problem
    six = level_set(6)[0]
    # The default offset (8 dBm) puts the 0.25 m level at -1.04 dBm: refused, with why.
    reason = power_plan_problem(six, 8.0)
    assert reason is not None and '-1.04 dBm' in reason and 'offset' in reason
    # On a 26 dBm module an offset of 12 dBm fits: 2.96 to 24 dBm, in 0.01 dBm units.
    assert power_plan_problem(six, 12.0, max_power_dbm=26.0) is None
    assert level_powers(six, 12.0) == (2.96, 8.98, 15.0, 18.0, 21.0, 24.0)
    # ... but not on a 20 dBm one (the plan spans 21.04 dB).
    assert '21.04 dB' in power_plan_problem(six, 12.0, max_power_dbm=20.0)
    assert power_plan_problem((3.0, 3.001), 8.0) is not None     # one 0.01 dBm step
    assert 'no power' in power_plan_problem((3.0, 6.0), {3.0: 11.0})


def test_a_backend_given_the_plan_refuses_levels_it_cannot_send(emulator, clock):
    from rfid_core.sensor_model import level_set
    six = level_set(6)[0]
    with pytest.raises(ValueError, match='scan plan'):
        SerialBackend(emulator.path, intensity_to_dbm=8.0, clock=clock, intensities_db=six)
    backend = SerialBackend(emulator.path, target_epc=TARGET, intensity_to_dbm=12.0,
                            clock=clock, intensities_db=six, timeout=0.15)
    try:
        assert backend.read(12.0, 0.0).status == ReadStatus.OK   # 24 dBm on a 26 dBm module
        assert emulator.power_dbm == 24.0
    finally:
        backend.close()


def test_a_level_above_the_learnt_rating_is_refused_not_clamped(clock):
    with M100Emulator(tags_model(), max_power_dbm=20.0, hardware='M100 20dBm V1.0') as emu:
        backend = SerialBackend(emu.path, target_epc=TARGET, intensity_to_dbm=12.0,
                                clock=clock, intensities_db=(3.0, 12.0), timeout=0.15)
        try:
            result = backend.read(12.0, 0.0)   # 24 dBm asked of a 20 dBm module
            assert result.status != ReadStatus.OK and '24 dBm' in result.error
            assert backend.health().counters['refused_power'] == 1
            assert backend.health().counters['clamped_power'] == 0
        finally:
            backend.close()
