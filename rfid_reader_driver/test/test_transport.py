"""The pyserial transport: URLs, transactions, timeouts, idle flush, I/O errors."""

from __future__ import annotations

import socket
import threading

import pytest

from rfid_reader_driver.emulator import M100Emulator
from rfid_reader_driver.protocols import m100
from rfid_reader_driver.protocols.base import (
    CommandFrame,
    DecodeFault,
    PowerResponse,
    TRUNCATED,
)
from rfid_reader_driver.transport import SerialTransport, TransportError


def never(_event) -> bool:
    return False


@pytest.fixture
def loop():
    transport = SerialTransport('loop://')
    transport.open()
    yield transport
    transport.close()


@pytest.mark.parametrize('kwargs', [
    {'port': ''}, {'port': None}, {'port': 'loop://', 'baudrate': 0},
    {'port': 'loop://', 'baudrate': 'fast'}, {'port': 'loop://', 'idle_gap': -1.0},
    {'port': 'loop://', 'poll_interval': float('nan')},
])
def test_bad_settings_raise_value_error(kwargs):
    with pytest.raises(ValueError):
        SerialTransport(**kwargs)


def test_absent_device_raises_transport_error(tmp_path):
    transport = SerialTransport(str(tmp_path / 'no_such_tty'))
    with pytest.raises(TransportError):
        transport.open()
    assert not transport.is_open


def test_io_on_a_closed_port_raises_transport_error():
    transport = SerialTransport('loop://')
    with pytest.raises(TransportError):
        transport.write(b'\x00')
    with pytest.raises(TransportError):
        transport.read()


def test_transact_over_a_pyserial_url(loop):
    # loop:// echoes, so the request itself comes back as a command frame.
    exchange = loop.transact(m100.encode_get_power(), m100.M100Decoder(),
                             lambda e: isinstance(e, CommandFrame), timeout=1.0)
    assert exchange.done and not exchange.timed_out
    assert exchange.messages == [CommandFrame(m100.CMD_GET_POWER, b'')]


def test_transact_times_out_without_answer(loop):
    exchange = loop.transact(None, m100.M100Decoder(), never, timeout=0.05)
    assert exchange.timed_out and not exchange.done and exchange.events == []


def test_partial_frame_is_flushed_after_an_idle_gap(loop):
    loop.write(m100.encode_power_response(20.0)[:5])
    exchange = loop.transact(None, m100.M100Decoder(),
                             lambda e: isinstance(e, DecodeFault), timeout=5.0)
    assert exchange.done and not exchange.timed_out
    assert exchange.faults[0].kind == TRUNCATED


def test_quiet_ends_an_answer_without_terminator(loop):
    loop.write(m100.encode_tag_notification('E200', -50))
    exchange = loop.transact(None, m100.M100Decoder(), never, timeout=5.0, quiet=0.02)
    assert not exchange.timed_out and len(exchange.messages) == 1


def test_stale_input_is_discarded_before_a_request(loop):
    late = m100.encode_error(0x15)
    loop.write(late)  # loop:// has it back at once, like a late answer to an earlier request
    exchange = loop.transact(m100.encode_get_power(), m100.M100Decoder(),
                             lambda e: isinstance(e, CommandFrame), timeout=1.0)
    assert exchange.messages == [CommandFrame(m100.CMD_GET_POWER, b'')]
    assert loop.stale_bytes == len(late)


def test_socket_url_reader():
    server = socket.socket()
    server.bind(('127.0.0.1', 0))
    server.listen(1)
    port = server.getsockname()[1]

    def serve():
        conn, _ = server.accept()
        with conn:
            decoder = m100.M100Decoder()
            while True:
                data = conn.recv(256)
                if not data:
                    return
                if any(isinstance(e, CommandFrame) for e in decoder.feed(data)):
                    conn.sendall(m100.encode_power_response(26.0))

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    transport = SerialTransport(f'socket://127.0.0.1:{port}')
    transport.open()
    try:
        exchange = transport.transact(m100.encode_get_power(), m100.M100Decoder(),
                                      lambda e: isinstance(e, PowerResponse), timeout=2.0)
        assert exchange.messages == [PowerResponse(26.0)]
    finally:
        transport.close()
        server.close()
        thread.join(timeout=2.0)


def test_device_gone_raises_transport_error_and_closes():
    with M100Emulator() as emulator:
        transport = SerialTransport(emulator.path)
        transport.open()
        decoder = m100.M100Decoder()
        ok = transport.transact(m100.encode_get_power(), decoder,
                                lambda e: isinstance(e, PowerResponse), timeout=1.0)
        assert ok.done
        emulator.disconnect()
        with pytest.raises(TransportError):
            transport.transact(m100.encode_get_power(), decoder,
                               lambda e: isinstance(e, PowerResponse), timeout=1.0)
        assert not transport.is_open
        with pytest.raises(TransportError):
            transport.open()
        emulator.reconnect()
        transport.open()
        again = transport.transact(m100.encode_get_power(), decoder,
                                   lambda e: isinstance(e, PowerResponse), timeout=1.0)
        assert again.done
        transport.close()
