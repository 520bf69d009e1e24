"""M100 frames: known examples, round trips, and a fuzzed decoder."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from rfid_reader_driver.protocols import get_protocol, m100, ProtocolError
from rfid_reader_driver.protocols.base import (
    CommandAck,
    CommandFrame,
    DecodeFault,
    ErrorResponse,
    FAULT_KINDS,
    HardwareVersion,
    PowerResponse,
    TagNotification,
    UnknownFrame,
)

H = bytes.fromhex
TAG_EXAMPLE = H('BB 02 22 00 11 C9 34 00 30 75 1F EB 70 5C 59 04 E3 D5 0D 70 3A 76 EF 7E')
MESSAGE_TYPES = (
    TagNotification, ErrorResponse, PowerResponse, CommandAck, HardwareVersion, CommandFrame,
    UnknownFrame,
)


def decode_all(data: bytes) -> list:
    dec = m100.M100Decoder()
    return dec.feed(data) + dec.flush()


def messages(events: list) -> list:
    return [e for e in events if not isinstance(e, DecodeFault)]


def test_crc16_genibus_check_value():
    # The catalogue check value of CRC-16/GENIBUS over '123456789'.
    assert m100.crc16_genibus(b'123456789') == 0xD64E


@pytest.mark.parametrize('frame', [
    'BB 00 22 00 00 22 7E', 'BB 01 FF 00 01 15 16 7E', 'BB 00 B6 00 02 07 D0 8F 7E',
    'BB 01 B6 00 01 00 B8 7E', 'BB 00 B7 00 00 B7 7E', 'BB 01 B7 00 02 07 D0 91 7E',
    'BB 00 03 00 01 00 04 7E', TAG_EXAMPLE.hex(' '),
])
def test_example_checksums(frame):
    raw = H(frame)
    assert m100.checksum(raw[1:-2]) == raw[-2]


def test_encoders_match_documented_commands():
    assert m100.encode_single_poll() == H('BB 00 22 00 00 22 7E')
    assert m100.encode_set_power(20.0) == H('BB 00 B6 00 02 07 D0 8F 7E')
    assert m100.encode_get_power() == H('BB 00 B7 00 00 B7 7E')
    assert m100.encode_hardware_version() == H('BB 00 03 00 01 00 04 7E')
    assert m100.encode_error(0x15) == H('BB 01 FF 00 01 15 16 7E')
    assert m100.encode_ack(m100.CMD_SET_POWER) == H('BB 01 B6 00 01 00 B8 7E')
    assert m100.encode_power_response(20.0) == H('BB 01 B7 00 02 07 D0 91 7E')


def test_tag_example_decodes_to_known_fields():
    (tag,) = decode_all(TAG_EXAMPLE)
    assert tag == TagNotification(-55.0, 0x3400, '30751FEB705C5904E3D50D70', True)


def test_tag_encoder_reproduces_example():
    assert m100.encode_tag_notification('30751FEB705C5904E3D50D70', -55, pc=0x3400) == TAG_EXAMPLE


def test_known_responses_decode():
    assert decode_all(H('BB 01 FF 00 01 15 16 7E')) == [
        ErrorResponse(0x15, 'no tag answered', True)]
    assert decode_all(H('BB 01 B6 00 01 00 B8 7E')) == [CommandAck(0xB6, 0)]
    assert decode_all(H('BB 01 B7 00 02 07 D0 91 7E')) == [PowerResponse(20.0)]
    assert decode_all(H('BB 00 22 00 00 22 7E')) == [CommandFrame(0x22, b'')]
    (err,) = decode_all(m100.encode_error(0x17))
    assert err.code == 0x17 and not err.no_tag


def test_version_response_and_max_power():
    (ver,) = decode_all(m100.encode_version_response('M100 26dBm V1.0'))
    assert ver == HardwareVersion(0, 'M100 26dBm V1.0')
    assert m100.max_power_from_version(ver.text) == 26.0
    assert m100.max_power_from_version('QM100 30 dBm') == 30.0
    assert m100.max_power_from_version('unknown module') is None


@given(epc=st.binary(max_size=62).map(lambda b: b[:len(b) // 2 * 2]),
       rssi=st.integers(-128, 127))
def test_tag_round_trip(epc, rssi):
    (tag,) = decode_all(m100.encode_tag_notification(epc.hex(), rssi))
    assert tag.epc == epc.hex().upper() and tag.rssi == rssi and tag.crc_ok


@given(dbm=st.integers(0, 0xFFFF).map(lambda c: c / 100))
def test_power_round_trip(dbm):
    (resp,) = decode_all(m100.encode_power_response(dbm))
    assert resp.dbm == pytest.approx(dbm)
    (cmd,) = decode_all(m100.encode_set_power(dbm))
    assert int.from_bytes(cmd.params, 'big') == round(dbm * 100)


def test_bad_crc_is_delivered_flagged_and_counted():
    dec = m100.M100Decoder()
    (tag,) = dec.feed(m100.encode_tag_notification('E200', -40, crc=0x1234))
    assert not tag.crc_ok and dec.counters['bad_crc'] == 1


def test_bad_checksum_truncation_garbage_are_counted_and_resynchronised():
    good = m100.encode_error(0x15)
    bad_cs = bytearray(good)
    bad_cs[-2] ^= 0xFF
    dec = m100.M100Decoder()
    events = dec.feed(b'\x01\x02\x03' + bytes(bad_cs) + TAG_EXAMPLE[:9] + good)
    events += dec.flush()
    assert messages(events) == [ErrorResponse(0x15, 'no tag answered', True)]
    assert dec.counters['bad_checksum'] == 1
    assert dec.counters['truncated'] >= 1
    assert dec.counters['garbage_bytes'] >= 3


def test_truncated_tail_is_reported_on_flush():
    dec = m100.M100Decoder()
    assert dec.feed(TAG_EXAMPLE[:10]) == []
    assert dec.pending == 10
    events = dec.flush()
    assert dec.counters['truncated'] == 1 and dec.pending == 0
    assert all(isinstance(e, DecodeFault) for e in events)


def test_false_header_with_huge_length_does_not_hide_a_frame():
    dec = m100.M100Decoder()
    events = dec.feed(H('BB 01 22 FF FF') + m100.encode_error(0x15))
    assert messages(events) == [ErrorResponse(0x15, 'no tag answered', True)]
    assert dec.counters['bad_length'] == 1


def test_false_header_in_noise_is_recovered_on_flush():
    dec = m100.M100Decoder()
    events = dec.feed(H('BB 01 22 00 40') + m100.encode_error(0x15))
    assert messages(events) == []  # still waiting for the 64 declared bytes
    assert messages(dec.flush()) == [ErrorResponse(0x15, 'no tag answered', True)]


def test_malformed_payloads_are_faults():
    wrong_pc = m100.encode_frame(2, 0x22, bytes((0xC9, 0x30, 0x00, 0xAA, 0xBB, 0x00, 0x00)))
    short_power = m100.encode_frame(1, 0xB7, b'\x07')
    dec = m100.M100Decoder()
    events = dec.feed(wrong_pc + short_power + m100.encode_frame(1, 0xFF))
    assert [e.kind for e in events] == ['bad_payload'] * 3
    assert dec.counters['bad_payload'] == 3


@pytest.mark.parametrize('call', [
    lambda: m100.encode_set_power(float('nan')),
    lambda: m100.encode_set_power(-1.0),
    lambda: m100.encode_set_power(700.0),
    lambda: m100.encode_set_power('20'),
    lambda: m100.encode_set_power(True),
    lambda: m100.encode_tag_notification('XYZ', -50),
    lambda: m100.encode_tag_notification('ABC', -50),
    lambda: m100.encode_tag_notification('AB' * 64, -50),
    lambda: m100.encode_frame(256, 0),
    lambda: m100.encode_frame(0, 0, b'\x00' * 600),
    lambda: m100.encode_multi_poll(0),
    lambda: m100.M100Decoder().feed('text'),
    lambda: get_protocol('thingmagic-nope'),
])
def test_bad_arguments_raise_protocol_error(call):
    with pytest.raises(ProtocolError):
        call()


def test_protocol_interface():
    proto = get_protocol('m100')
    assert proto.encode_inventory() == m100.encode_single_poll()
    assert proto.encode_set_power(20) == m100.encode_set_power(20)
    assert proto.max_power_from_version('M100 20dBm') == 20.0
    assert proto.new_decoder().pending == 0


@settings(max_examples=10000, deadline=None)
@given(data=st.binary(max_size=300), split=st.integers(0, 300))
def test_fuzz_any_bytes_give_only_messages_or_declared_faults(data, split):
    dec = m100.M100Decoder()
    events = dec.feed(data[:split]) + dec.feed(data[split:]) + dec.flush()
    assert dec.pending == 0
    for event in events:
        assert isinstance(event, MESSAGE_TYPES + (DecodeFault,))
        if isinstance(event, DecodeFault):
            assert event.kind in FAULT_KINDS
    faults = [e for e in events if isinstance(e, DecodeFault)]
    assert dec.counters['garbage_bytes'] == sum(f.discarded for f in faults if f.kind == 'garbage')
    assert dec.counters['frames'] == len(messages(events))


_frames = st.one_of(
    st.integers(0, 0xFF).map(m100.encode_error),
    st.integers(0, 0xFFFF).map(lambda c: m100.encode_power_response(c / 100)),
    st.tuples(st.binary(min_size=0, max_size=16), st.integers(-128, 127)).map(
        lambda t: m100.encode_tag_notification(t[0][:len(t[0]) // 2 * 2].hex(), t[1])),
    st.just(m100.encode_ack(m100.CMD_SET_POWER)),
)
_noise = st.binary(max_size=40).map(lambda b: b.replace(b'\xbb', b'\x00'))


@settings(max_examples=2000, deadline=None)
@given(parts=st.lists(st.tuples(_noise, _frames), max_size=8), tail=_noise,
       chunk=st.integers(1, 64))
def test_frames_embedded_in_garbage_are_all_recovered(parts, tail, chunk):
    stream = b''.join(n + f for n, f in parts) + tail
    dec = m100.M100Decoder()
    events = []
    for i in range(0, len(stream), chunk):
        events += dec.feed(stream[i:i + chunk])
    events += dec.flush()
    assert messages(events) == [decode_all(f)[0] for _, f in parts]
    assert dec.counters['garbage_bytes'] == sum(len(n) for n, _ in parts) + len(tail)


@settings(max_examples=1000, deadline=None)
@given(junk=st.binary(min_size=1, max_size=2000))
def test_buffer_stays_bounded(junk):
    dec = m100.M100Decoder()
    dec.feed(junk * 3)
    assert dec.pending <= m100.MAX_FRAME
