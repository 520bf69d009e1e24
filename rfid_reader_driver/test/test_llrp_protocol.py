"""The LLRP codec against messages recorded from a real reader by another project (golden
vectors: EdgeX's device-rfid-llrp-go, Apache-2.0, an Impinj Speedway R420; see
data/llrp_edgex_vectors.json for the source and licence), its own encodings byte for byte,
and untrusted bytes."""

import json
import math
import pathlib
import struct

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from rfid_reader_driver.protocols import llrp

VECTORS = json.loads((pathlib.Path(__file__).parent / 'data' / 'llrp_edgex_vectors.json')
                     .read_text())


@pytest.mark.parametrize('case', VECTORS['ro_access_reports'],
                         ids=lambda c: c['epc'][-4:])
def test_recorded_tag_reports_decode_as_recorded(case):
    (tag,) = llrp.tag_reads(bytes.fromhex(case['body']))
    assert tag.epc == case['epc']
    assert tag.antenna == case['antenna']
    assert tag.peak_rssi == case['peak_rssi']
    assert tag.first_seen_us == case['first_seen_utc_us']
    # A Speedway without Impinj's extensions enabled reports no phase, channel or Doppler.
    assert math.isnan(tag.phase) and math.isnan(tag.doppler_hz) and tag.channel == 0


def test_recorded_capabilities_give_the_power_table_and_hop_table():
    case = VECTORS['get_reader_capabilities_response']
    caps = llrp.capabilities(bytes.fromhex(case['body']))
    assert caps.status.ok and case['status'] == 0
    assert (caps.max_antennas, caps.manufacturer, caps.model, caps.firmware) == (
        case['max_antennas'], case['manufacturer'], case['model'], case['firmware'])
    assert caps.manufacturer == llrp.IMPINJ
    assert caps.powers == {int(k): v / 100.0 for k, v in case['powers'].items()}
    assert min(caps.powers.values()) == 10.0 and max(caps.powers.values()) == 30.0
    assert caps.channels == tuple(1e3 * f for f in case['hop_table_1_khz'])
    # 0.25 dB steps: every quarter dB from 10 to 30 dBm is in the table.
    assert llrp.nearest_power(caps.powers, 21.25) == (46, 21.25)


def test_recorded_reader_event_is_a_connection_close():
    case = VECTORS['reader_event_notification']
    event = llrp.reader_event(bytes.fromhex(case['body']))
    assert event.connection_closed is case['connection_close'] is True
    assert event.timestamp_us == case['utc_timestamp_us']
    assert event.connection_attempt is None


def test_recorded_close_connection_response_is_success():
    case = VECTORS['close_connection_response']
    assert llrp.status_of(bytes.fromhex(case['body'])) == llrp.Status(case['status'], '')


def test_header_layout_and_framing_across_chunks():
    frame = llrp.keepalive_ack(0x01020304)
    assert frame == bytes.fromhex('0448' '0000000a' '01020304')  # version 1, type 72
    two = llrp.get_reader_capabilities(7) + frame
    framer = llrp.Framer()
    out = []
    for i in range(len(two)):  # a byte at a time, as TCP may deliver it
        out += framer.feed(two[i:i + 1])
    assert [(m.version, m.type, m.id, m.body) for m in out] == [
        (1, llrp.GET_READER_CAPABILITIES, 7, b'\x00'), (1, llrp.KEEPALIVE_ACK, 0x01020304, b'')]
    assert framer.pending == 0


def test_a_broken_length_cannot_be_framed():
    with pytest.raises(llrp.Malformed):
        llrp.Framer().feed(struct.pack('!HII', 0x0400 | 61, 4, 1))
    with pytest.raises(llrp.Malformed):
        llrp.Framer().feed(struct.pack('!HII', 0x0400 | 61, llrp.MAX_MESSAGE + 1, 1))


def test_rospec_encodes_the_port_power_and_report_fields():
    spec = llrp.rospec(9, antenna=3, power_index=46, impinj=True)
    ((kind, value),) = list(llrp.params(spec))
    assert kind == llrp.P_ROSPEC
    assert struct.unpack_from('!IBB', value) == (9, 0, 0)
    subs = dict(llrp.params(value, 6))
    aispec = subs[llrp.P_AISPEC]
    assert struct.unpack_from('!HH', aispec) == (1, 3)
    inner = dict(llrp.params(aispec, 4))
    config = dict(llrp.params(inner[llrp.P_INVENTORY_PARAMETER_SPEC], 3))
    antenna = config[llrp.P_ANTENNA_CONFIGURATION]
    assert struct.unpack_from('!H', antenna) == (3,)
    transmitter = dict(llrp.params(antenna, 2))[llrp.P_RF_TRANSMITTER]
    assert struct.unpack('!HHH', transmitter) == (1, 1, 46)
    report = subs[llrp.P_RO_REPORT_SPEC]
    assert struct.unpack_from('!BH', report) == (2, 1)  # a report per tag
    selector = dict(llrp.params(report, 3))
    flags = struct.unpack('!H', selector[llrp.P_TAG_REPORT_CONTENT_SELECTOR])[0]
    # antenna, channel, peak RSSI, first seen
    assert flags == 0x1E00
    vendor, sub = struct.unpack_from('!II', selector[llrp.P_CUSTOM])
    assert (vendor, sub) == (llrp.IMPINJ, llrp.IMPINJ_TAG_REPORT_CONTENT_SELECTOR)


def test_impinj_fields_of_a_tag_report():
    body = llrp.tlv(llrp.P_TAG_REPORT_DATA, b'',
                    bytes([0x80 | llrp.TV_EPC_96]) + bytes(range(12)),
                    bytes([0x80 | llrp.TV_ANTENNA_ID]) + struct.pack('!H', 2),
                    bytes([0x80 | llrp.TV_PEAK_RSSI]) + struct.pack('!b', -60),
                    bytes([0x80 | llrp.TV_CHANNEL_INDEX]) + struct.pack('!H', 7),
                    llrp.custom(llrp.IMPINJ, llrp.IMPINJ_RF_PHASE_ANGLE, struct.pack('!H', 1024)),
                    llrp.custom(llrp.IMPINJ, llrp.IMPINJ_PEAK_RSSI, struct.pack('!h', -5925)),
                    llrp.custom(llrp.IMPINJ, llrp.IMPINJ_RF_DOPPLER, struct.pack('!h', -40)))
    (tag,) = llrp.tag_reads(body)
    assert tag.epc == bytes(range(12)).hex().upper()
    assert (tag.antenna, tag.channel) == (2, 7)
    assert tag.phase == pytest.approx(math.pi / 2)
    assert tag.peak_rssi == pytest.approx(-59.25)  # the finer of the two
    assert tag.doppler_hz == pytest.approx(-2.5)


@pytest.mark.parametrize('body', [
    llrp.tlv(llrp.P_TAG_REPORT_DATA, b'', bytes([0x80 | llrp.TV_ANTENNA_ID]) + b'\x00\x01'),
    llrp.tlv(llrp.P_TAG_REPORT_DATA, b'', bytes([0x80 | 99]) + b'\x00'),
    llrp.tlv(llrp.P_TAG_REPORT_DATA, b'', bytes([0x80 | llrp.TV_EPC_96]) + b'\x00' * 12)[:-3],
    b'\x00\xf0\x00\x02',
])
def test_malformed_tag_reports_are_refused(body):
    with pytest.raises(llrp.Malformed):
        llrp.tag_reads(body)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_decoders_raise_only_malformed_for_any_bytes(data):
    for decode in (llrp.tag_reads, llrp.capabilities, llrp.reader_event, llrp.status_of):
        try:
            decode(data)
        except llrp.Malformed:
            pass
    try:
        llrp.Framer().feed(data)
    except llrp.Malformed:
        pass
