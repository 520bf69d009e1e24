"""The pty emulator: the protocol end to end at the wire level, faults, life cycle, CLI."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from rfid_reader_driver.emulator import (
    EmulatorError,
    Fault,
    M100Emulator,
    main,
    static_tags,
    StaticTag,
)
from rfid_reader_driver.protocols import m100
from rfid_reader_driver.protocols.base import (
    CommandAck,
    ErrorResponse,
    HardwareVersion,
    PowerResponse,
    TagNotification,
)
from rfid_reader_driver.transport import SerialTransport, TransportError

EPC_NEAR = 'E20034120000000000000001'
EPC_FAR = 'E20034120000000000000002'


def is_reply(event) -> bool:
    return isinstance(event, (CommandAck, ErrorResponse, PowerResponse, HardwareVersion))


class Client:
    """A raw wire-level client of the emulator."""

    def __init__(self, path: str) -> None:
        self.transport = SerialTransport(path)
        self.transport.open()
        self.decoder = m100.M100Decoder()

    def ask(self, request: bytes, until=is_reply, timeout: float = 1.0, quiet=None):
        return self.transport.transact(request, self.decoder, until, timeout, quiet)

    def inventory(self, timeout: float = 1.0):
        exchange = self.ask(m100.encode_single_poll(), lambda e: isinstance(e, ErrorResponse),
                            timeout=timeout, quiet=0.05)
        return exchange.messages

    def close(self) -> None:
        self.transport.close()


@pytest.fixture
def emulator():
    tags = static_tags([StaticTag(EPC_NEAR, -48.0, 10.0), StaticTag(EPC_FAR, -70.0, 22.0)])
    with M100Emulator(tags, max_power_dbm=26.0, hardware='M100 26dBm V1.0') as emu:
        yield emu


@pytest.fixture
def client(emulator):
    c = Client(emulator.path)
    yield c
    c.close()


def test_protocol_end_to_end(emulator, client):
    assert client.ask(m100.encode_hardware_version()).messages == [
        HardwareVersion(0, 'M100 26dBm V1.0')]
    assert client.ask(m100.encode_set_power(8.0)).messages == [CommandAck(0xB6, 0)]
    assert client.ask(m100.encode_get_power()).messages == [PowerResponse(8.0)]
    assert client.inventory() == [ErrorResponse(0x15, 'no tag answered', True)]
    client.ask(m100.encode_set_power(15.0))
    assert client.inventory() == [TagNotification(-48.0, 0x3000, EPC_NEAR, True)]
    client.ask(m100.encode_set_power(25.0))
    assert [t.epc for t in client.inventory()] == [EPC_NEAR, EPC_FAR]
    assert emulator.stats['inventories'] == 3


def test_power_above_the_module_maximum_is_rejected(emulator, client):
    assert client.ask(m100.encode_set_power(30.0)).messages == [CommandAck(0xB6, 1)]
    assert client.ask(m100.encode_get_power()).messages == [PowerResponse(20.0)]
    assert emulator.stats['power_over_max'] == 1


def test_refused_power_is_acked_but_not_applied(emulator, client):
    emulator.refuse_power(lambda dbm: dbm > 18.0)
    assert client.ask(m100.encode_set_power(24.0)).messages == [CommandAck(0xB6, 0)]
    assert client.ask(m100.encode_get_power()).messages == [PowerResponse(20.0)]
    assert emulator.stats['power_refused'] == 1


def test_multi_poll_and_stop(emulator, client):
    exchange = client.ask(m100.encode_multi_poll(3), lambda e: False, timeout=2.0, quiet=0.1)
    assert [t.epc for t in exchange.messages] == [EPC_NEAR] * 3
    assert client.ask(m100.encode_stop_multi_poll()).messages == [CommandAck(0x28, 0)]


def test_unknown_command_is_a_command_error(client):
    (reply,) = client.ask(m100.encode_frame(0, 0x99, b'')).messages
    assert reply.code == m100.ERR_COMMAND


@pytest.mark.parametrize('fault, counter', [
    (Fault.BAD_CHECKSUM, 'bad_checksum'), (Fault.TRUNCATE, 'truncated'),
])
def test_frame_faults_reach_the_wire(emulator, client, fault, counter):
    emulator.inject(fault)
    exchange = client.ask(m100.encode_get_power(), timeout=0.3)
    assert exchange.messages == []
    assert client.decoder.counters[counter] == 1
    assert emulator.stats[f'fault_{fault.value}'] == 1
    assert client.ask(m100.encode_get_power()).messages == [PowerResponse(20.0)]


def test_garbage_precedes_a_good_frame(emulator, client):
    emulator.inject(Fault.GARBAGE, 2)
    assert client.ask(m100.encode_get_power()).messages == [PowerResponse(20.0)]
    assert client.ask(m100.encode_get_power()).messages == [PowerResponse(20.0)]
    assert client.decoder.counters['garbage_bytes'] >= 1
    assert emulator.pending_faults()[Fault.GARBAGE] == 0


def test_bad_crc_applies_to_tag_answers_only(emulator, client):
    emulator.inject(Fault.BAD_CRC)
    assert client.ask(m100.encode_get_power()).messages == [PowerResponse(20.0)]
    (tag,) = client.inventory()
    assert tag.epc == EPC_NEAR and not tag.crc_ok
    assert client.decoder.counters['bad_crc'] == 1


def test_silence_and_delay(emulator, client):
    emulator.silent = True
    assert client.ask(m100.encode_get_power(), timeout=0.1).timed_out
    emulator.silent = False
    emulator.inject(Fault.SILENCE)
    assert client.ask(m100.encode_get_power(), timeout=0.1).timed_out
    emulator.delay_s = 0.2
    emulator.inject(Fault.DELAY)
    assert client.ask(m100.encode_get_power(), timeout=0.05).timed_out
    late = client.ask(None, timeout=1.0)
    assert late.messages == [PowerResponse(20.0)]


def test_disconnect_and_reconnect_through_the_stable_link(emulator, client):
    assert os.path.islink(emulator.path) and emulator.connected
    emulator.disconnect()
    assert not os.path.lexists(emulator.path) and not emulator.connected
    assert emulator.pty_path == ''
    emulator.reconnect()
    assert os.path.realpath(emulator.path) == emulator.pty_path
    fresh = Client(emulator.path)
    try:
        assert fresh.ask(m100.encode_get_power()).messages == [PowerResponse(20.0)]
    finally:
        fresh.close()
    assert emulator.stats['disconnects'] == 1 and emulator.stats['reconnects'] == 1


def test_disconnect_after_answers_then_vanishes(emulator, client):
    emulator.disconnect_after(2)
    assert client.ask(m100.encode_get_power()).done
    assert client.ask(m100.encode_get_power()).done
    with pytest.raises(TransportError):
        client.ask(m100.encode_get_power(), timeout=0.2)
        # Bounded wait for the emulator thread to close the pty (generous: a loaded host).
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            client.ask(None, lambda e: False, timeout=0.01)
    assert not emulator.connected and emulator.stats['commands'] == 2


def test_tags_for_errors_do_not_stop_the_emulator(emulator, client):
    def broken(power_dbm):
        raise RuntimeError('sensor model failed')
    emulator.set_tags_for(broken)
    (reply,) = client.inventory()
    assert reply.code == m100.ERR_READ_FAILED
    emulator.set_tags_for(lambda p: [('not hex', -40.0)])
    (reply,) = client.inventory()
    assert reply.code == m100.ERR_READ_FAILED
    assert emulator.stats['tags_for_errors'] == 2
    emulator.set_tags_for(lambda p: [(EPC_FAR, -61.4)])
    (tag,) = client.inventory()
    assert tag.epc == EPC_FAR and tag.rssi == -61.0


def test_tags_for_receives_the_current_power(emulator, client):
    seen = []
    emulator.set_tags_for(lambda p: seen.append(p) or [])
    client.ask(m100.encode_set_power(12.5))
    client.inventory()
    assert seen == [12.5]


def test_close_removes_the_link_and_stops():
    emulator = M100Emulator().start()
    path = emulator.path
    assert os.path.islink(path)
    emulator.close()
    assert not os.path.lexists(path)
    assert not os.path.exists(os.path.dirname(path))


def test_given_link_path_is_used(tmp_path):
    link = str(tmp_path / 'rfid0')
    with M100Emulator(link_path=link) as emulator:
        assert emulator.path == link and os.path.realpath(link) == emulator.pty_path
    with pytest.raises(EmulatorError):
        M100Emulator(link_path=str(tmp_path / 'missing_dir' / 'rfid0')).start()


@pytest.mark.parametrize('kwargs', [
    {'tags_for': 42}, {'max_power_dbm': float('nan')}, {'power_dbm': 40.0},
    {'hardware': 'M100 \u00b5'}, {'garbage_size': 0}, {'line_baud': 0}, {'delay_s': -1.0},
])
def test_bad_settings_raise(kwargs):
    with pytest.raises((ValueError, m100.ProtocolError)):
        M100Emulator(**kwargs)
    with pytest.raises(ValueError):
        M100Emulator().inject('no-such-fault')


def test_main_rejects_bad_tags(capsys):
    with pytest.raises(SystemExit):
        main(['--tag', 'XYZ:-50'])


def test_main_standalone_prints_the_path_and_serves():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen(
        [sys.executable, '-m', 'rfid_reader_driver.emulator', '--tag', f'{EPC_NEAR}:-50:0',
         '--max-power', '30'],
        stdout=subprocess.PIPE, text=True, env=env)
    try:
        path, pty_path = proc.stdout.readline().split()
        assert os.path.realpath(path) == pty_path
        client = Client(path)
        try:
            assert client.ask(m100.encode_hardware_version()).messages[0].text == \
                'M100 30dBm V1.0'
            assert client.inventory()[0].epc == EPC_NEAR
        finally:
            client.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=5) == 0
        proc.stdout.close()
    assert not os.path.lexists(path)
