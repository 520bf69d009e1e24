"""LLRP (EPCglobal Low Level Reader Protocol 1.0.1 / 1.1) messages, ROS-free: the few an
inventory client needs, encoded and decoded with :mod:`struct`.

Written from the LLRP specification (message and parameter layouts of sections 16 and 17):
a message is a 10-byte header (3 reserved bits, 3-bit version, 10-bit type; u32 length of
the whole message; u32 message id) and a body; a parameter is either TLV (u16 with the
10-bit type, u16 length including the 4-byte header, value) or TV (one byte: bit 7 set, the
7-bit type, then a value whose length the type fixes). Impinj's per-read extensions (phase,
peak RSSI in 0.01 dBm, Doppler) come as Custom parameters of vendor 25882.

Every decoder takes untrusted bytes and raises :class:`Malformed` (never another exception)
for a message it cannot read.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
import math
import struct

VERSION_1_0_1 = 1
HEADER = 10
# A larger message is taken for a broken stream (a capabilities answer is a few kB).
MAX_MESSAGE = 1 << 20

# Message types.
GET_READER_CAPABILITIES = 1
SET_READER_CONFIG = 3
CLOSE_CONNECTION_RESPONSE = 4
GET_READER_CAPABILITIES_RESPONSE = 11
SET_READER_CONFIG_RESPONSE = 13
CLOSE_CONNECTION = 14
ADD_ROSPEC = 20
DELETE_ROSPEC = 21
START_ROSPEC = 22
STOP_ROSPEC = 23
ENABLE_ROSPEC = 24
ADD_ROSPEC_RESPONSE = 30
DELETE_ROSPEC_RESPONSE = 31
START_ROSPEC_RESPONSE = 32
STOP_ROSPEC_RESPONSE = 33
ENABLE_ROSPEC_RESPONSE = 34
RO_ACCESS_REPORT = 61
KEEPALIVE = 62
READER_EVENT_NOTIFICATION = 63
KEEPALIVE_ACK = 72
ERROR_MESSAGE = 100
CUSTOM_MESSAGE = 1023

# TLV parameter types.
P_UTC_TIMESTAMP = 128
P_UPTIME = 129
P_GENERAL_DEVICE_CAPABILITIES = 137
P_REGULATORY_CAPABILITIES = 143
P_UHF_BAND_CAPABILITIES = 144
P_TRANSMIT_POWER_LEVEL = 145
P_FREQUENCY_INFORMATION = 146
P_FREQUENCY_HOP_TABLE = 147
P_FIXED_FREQUENCY_TABLE = 148
P_ROSPEC = 177
P_RO_BOUNDARY_SPEC = 178
P_ROSPEC_START_TRIGGER = 179
P_ROSPEC_STOP_TRIGGER = 182
P_AISPEC = 183
P_AISPEC_STOP_TRIGGER = 184
P_INVENTORY_PARAMETER_SPEC = 186
P_KEEPALIVE_SPEC = 220
P_ANTENNA_CONFIGURATION = 222
P_RF_TRANSMITTER = 224
P_EVENTS_AND_REPORTS = 226
P_RO_REPORT_SPEC = 237
P_TAG_REPORT_CONTENT_SELECTOR = 238
P_TAG_REPORT_DATA = 240
P_EPC_DATA = 241
P_READER_EVENT_NOTIFICATION_SPEC = 244
P_EVENT_NOTIFICATION_STATE = 245
P_READER_EVENT_NOTIFICATION_DATA = 246
P_ROSPEC_EVENT = 249
P_READER_EXCEPTION_EVENT = 252
P_ANTENNA_EVENT = 255
P_CONNECTION_ATTEMPT_EVENT = 256
P_CONNECTION_CLOSE_EVENT = 257
P_LLRP_STATUS = 287
P_CUSTOM = 1023

# TV parameter types and their value lengths (bytes).
TV_ANTENNA_ID = 1
TV_FIRST_SEEN_UTC = 2
TV_PEAK_RSSI = 6
TV_CHANNEL_INDEX = 7
TV_EPC_96 = 13
TV_LENGTHS = {1: 2, 2: 8, 3: 8, 4: 8, 5: 8, 6: 1, 7: 2, 8: 2, 9: 4, 10: 2, 11: 2, 12: 2, 13: 12,
              14: 2, 15: 2, 16: 4, 17: 2, 18: 4, 19: 2, 20: 2}

# Event types of EventNotificationState (ReaderEventNotificationSpec).
EVENT_ROSPEC = 2
EVENT_READER_EXCEPTION = 4
EVENT_ANTENNA = 8

STATUS_SUCCESS = 0
CONNECTION_SUCCESS = 0

# Impinj (vendor 25882) extensions.
IMPINJ = 25882
IMPINJ_ENABLE_EXTENSIONS = 21
IMPINJ_ENABLE_EXTENSIONS_RESPONSE = 22
IMPINJ_TAG_REPORT_CONTENT_SELECTOR = 50
IMPINJ_ENABLE_RF_PHASE_ANGLE = 52
IMPINJ_ENABLE_PEAK_RSSI = 53
IMPINJ_ENABLE_RF_DOPPLER = 67
IMPINJ_RF_PHASE_ANGLE = 56
IMPINJ_PEAK_RSSI = 57
IMPINJ_RF_DOPPLER = 68
# Phase 0..4095 spans one turn; Doppler comes in 1/16 Hz.
IMPINJ_PHASE_STEPS = 4096
IMPINJ_DOPPLER_SCALE = 16.0


class Malformed(ValueError):
    """Bytes that are not the LLRP they claim to be."""


@dataclass(frozen=True)
class Message:
    """One decoded message header and its body (undecoded)."""

    version: int
    type: int
    id: int
    body: bytes


# --- encoding -------------------------------------------------------------------------------

def message(msg_type: int, body: bytes = b'', message_id: int = 0,
            version: int = VERSION_1_0_1) -> bytes:
    """A whole message: the header, then ``body``."""
    return struct.pack('!HII', (version & 7) << 10 | (msg_type & 0x3FF), HEADER + len(body),
                       message_id & 0xFFFFFFFF) + body


def tlv(param_type: int, value: bytes = b'', *subs: bytes) -> bytes:
    """A TLV parameter: its fixed fields ``value`` then its sub-parameters."""
    payload = value + b''.join(subs)
    return struct.pack('!HH', param_type & 0x3FF, 4 + len(payload)) + payload


def custom(vendor: int, subtype: int, value: bytes = b'') -> bytes:
    """A Custom parameter (vendor, subtype, data)."""
    return tlv(P_CUSTOM, struct.pack('!II', vendor, subtype) + value)


def get_reader_capabilities(message_id: int, requested: int = 0) -> bytes:
    """GET_READER_CAPABILITIES (``requested`` 0: all)."""
    return message(GET_READER_CAPABILITIES, struct.pack('!B', requested), message_id)


def set_reader_config(message_id: int, keepalive_ms: int) -> bytes:
    """SET_READER_CONFIG: periodic keepalives every ``keepalive_ms``, ROSpec / exception /
    antenna events on, reports not held across a reconnect."""
    events = b''.join(tlv(P_EVENT_NOTIFICATION_STATE, struct.pack('!HB', kind, 0x80))
                      for kind in (EVENT_ROSPEC, EVENT_READER_EXCEPTION, EVENT_ANTENNA))
    body = (struct.pack('!B', 0)
            + tlv(P_READER_EVENT_NOTIFICATION_SPEC, b'', events)
            + tlv(P_KEEPALIVE_SPEC, struct.pack('!BI', 1, int(keepalive_ms)))
            + tlv(P_EVENTS_AND_REPORTS, struct.pack('!B', 0)))
    return message(SET_READER_CONFIG, body, message_id)


def rospec(rospec_id: int, antenna: int, power_index: int, impinj: bool = False) -> bytes:
    """An ROSpec parameter: one AISpec inventorying ``antenna`` at power table entry
    ``power_index``, started by START_ROSPEC and run until STOP_ROSPEC, one report per tag
    with the antenna, channel, peak RSSI and first-seen time (and Impinj's phase, peak RSSI
    and Doppler with ``impinj``)."""
    boundary = tlv(P_RO_BOUNDARY_SPEC, b'',
                   tlv(P_ROSPEC_START_TRIGGER, struct.pack('!B', 0)),
                   tlv(P_ROSPEC_STOP_TRIGGER, struct.pack('!BI', 0, 0)))
    antenna_config = tlv(P_ANTENNA_CONFIGURATION, struct.pack('!H', antenna),
                         tlv(P_RF_TRANSMITTER, struct.pack('!HHH', 1, 1, power_index)))
    inventory = tlv(P_INVENTORY_PARAMETER_SPEC, struct.pack('!HB', 1, 1), antenna_config)
    aispec = tlv(P_AISPEC, struct.pack('!HH', 1, antenna),
                 tlv(P_AISPEC_STOP_TRIGGER, struct.pack('!BI', 0, 0)), inventory)
    # Antenna, channel, peak RSSI, first seen; not ROSpec / spec index / IPS id / last seen /
    # seen count / AccessSpec id.
    selector = tlv(P_TAG_REPORT_CONTENT_SELECTOR, struct.pack('!H', 0b0001111000000000))
    vendor = b''
    if impinj:
        vendor = custom(IMPINJ, IMPINJ_TAG_REPORT_CONTENT_SELECTOR, b''.join(
            custom(IMPINJ, sub, struct.pack('!H', 1))
            for sub in (IMPINJ_ENABLE_RF_PHASE_ANGLE, IMPINJ_ENABLE_PEAK_RSSI,
                        IMPINJ_ENABLE_RF_DOPPLER)))
    report = tlv(P_RO_REPORT_SPEC, struct.pack('!BH', 2, 1), selector, vendor)
    return tlv(P_ROSPEC, struct.pack('!IBB', rospec_id, 0, 0), boundary, aispec, report)


def add_rospec(message_id: int, spec: bytes) -> bytes:
    """ADD_ROSPEC of an :func:`rospec` parameter."""
    return message(ADD_ROSPEC, spec, message_id)


def rospec_command(msg_type: int, message_id: int, rospec_id: int) -> bytes:
    """DELETE / START / STOP / ENABLE_ROSPEC of ``rospec_id`` (0: all, for DELETE)."""
    return message(msg_type, struct.pack('!I', rospec_id), message_id)


def keepalive_ack(message_id: int) -> bytes:
    """KEEPALIVE_ACK, echoing the keepalive's id."""
    return message(KEEPALIVE_ACK, b'', message_id)


def close_connection(message_id: int) -> bytes:
    """CLOSE_CONNECTION."""
    return message(CLOSE_CONNECTION, b'', message_id)


def impinj_enable_extensions(message_id: int) -> bytes:
    """Impinj's IMPINJ_ENABLE_EXTENSIONS custom message (needed for its per-read fields)."""
    return message(CUSTOM_MESSAGE, struct.pack('!IBI', IMPINJ, IMPINJ_ENABLE_EXTENSIONS, 0),
                   message_id)


# --- framing --------------------------------------------------------------------------------

class Framer:
    """Cuts a byte stream into messages. A header whose length cannot be right
    (:class:`Malformed`) leaves no way to find the next message: the caller drops the
    connection."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[Message]:
        """The whole messages ``data`` completes; Malformed for a broken length."""
        self._buf += data
        out: list[Message] = []
        while len(self._buf) >= HEADER:
            word, length, msg_id = struct.unpack_from('!HII', self._buf)
            if not HEADER <= length <= MAX_MESSAGE:
                raise Malformed(f'message length {length} outside [{HEADER}, {MAX_MESSAGE}]')
            if len(self._buf) < length:
                break
            body = bytes(self._buf[HEADER:length])
            del self._buf[:length]
            out.append(Message((word >> 10) & 7, word & 0x3FF, msg_id, body))
        return out

    @property
    def pending(self) -> int:
        """Bytes of an incomplete message held."""
        return len(self._buf)


def params(data: bytes, start: int = 0, end: int | None = None
           ) -> Iterator[tuple[int, bytes]]:
    """(type, value) of each parameter in ``data[start:end]``: TLV and TV alike (a TV's
    type is its 7 bits, below 128, a TLV's from 128 up). Malformed for a parameter that
    overruns its container or a TV of unknown length."""
    end = len(data) if end is None else end
    i = start
    while i < end:
        first = data[i]
        if first & 0x80:
            kind = first & 0x7F
            size = TV_LENGTHS.get(kind)
            if size is None:
                raise Malformed(f'TV parameter of unknown type {kind}')
            if i + 1 + size > end:
                raise Malformed(f'TV parameter {kind} overruns its container')
            yield kind, bytes(data[i + 1:i + 1 + size])
            i += 1 + size
            continue
        if i + 4 > end:
            raise Malformed('truncated parameter header')
        word, length = struct.unpack_from('!HH', data, i)
        if length < 4 or i + length > end:
            raise Malformed(f'parameter {word & 0x3FF} of length {length} overruns its '
                            'container')
        yield word & 0x3FF, bytes(data[i + 4:i + length])
        i += length


def _unpack(fmt: str, data: bytes, offset: int = 0) -> tuple:
    try:
        return struct.unpack_from(fmt, data, offset)
    except struct.error as err:
        raise Malformed(f'truncated field: {err}') from None


def _string(data: bytes, offset: int) -> tuple[str, int]:
    (n,) = _unpack('!H', data, offset)
    raw = data[offset + 2:offset + 2 + n]
    if len(raw) != n:
        raise Malformed('truncated string')
    return raw.decode('utf-8', 'replace'), offset + 2 + n


# --- decoding -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Status:
    """An LLRPStatus: code 0 is success."""

    code: int
    description: str = ''

    @property
    def ok(self) -> bool:
        return self.code == STATUS_SUCCESS


def status_of(body: bytes, skip: int = 0) -> Status:
    """The LLRPStatus of a response (after ``skip`` bytes of fixed fields)."""
    for kind, value in params(body, skip):
        if kind == P_LLRP_STATUS:
            (code,) = _unpack('!H', value)
            text, _ = _string(value, 2)
            return Status(code, text)
    raise Malformed('response without LLRPStatus')


@dataclass(frozen=True)
class Capabilities:
    """What GET_READER_CAPABILITIES_RESPONSE says that an inventory needs."""

    status: Status
    max_antennas: int = 0
    manufacturer: int = 0
    model: int = 0
    firmware: str = ''
    # Transmit power table: index -> dBm.
    powers: dict[int, float] = field(default_factory=dict)
    # Frequencies (Hz) of hop table 1 (or of the fixed table), by channel index from 1.
    channels: tuple[float, ...] = ()


def capabilities(body: bytes) -> Capabilities:
    """Decode GET_READER_CAPABILITIES_RESPONSE's body."""
    status = Status(-1, 'no status')
    out: dict = {}
    powers: dict[int, float] = {}
    hops: dict[int, tuple[float, ...]] = {}
    fixed: tuple[float, ...] = ()
    for kind, value in params(body):
        if kind == P_LLRP_STATUS:
            (code,) = _unpack('!H', value)
            status = Status(code, _string(value, 2)[0])
        elif kind == P_GENERAL_DEVICE_CAPABILITIES:
            n, _flags, maker, model = _unpack('!HHII', value)
            out.update(max_antennas=n, manufacturer=maker, model=model,
                       firmware=_string(value, 12)[0])
        elif kind == P_REGULATORY_CAPABILITIES:
            for k2, v2 in params(value, 4):
                if k2 != P_UHF_BAND_CAPABILITIES:
                    continue
                for k3, v3 in params(v2):
                    if k3 == P_TRANSMIT_POWER_LEVEL:
                        index, centi = _unpack('!Hh', v3)
                        powers[index] = centi / 100.0
                    elif k3 == P_FREQUENCY_INFORMATION:
                        for k4, v4 in params(v3, 1):
                            if k4 == P_FREQUENCY_HOP_TABLE:
                                table, _, count = _unpack('!BBH', v4)
                                hops[table] = tuple(
                                    1e3 * f for f in _unpack(f'!{count}I', v4, 4))
                            elif k4 == P_FIXED_FREQUENCY_TABLE:
                                (count,) = _unpack('!H', v4)
                                fixed = tuple(1e3 * f for f in _unpack(f'!{count}I', v4, 2))
    channels = hops.get(1) or (hops[min(hops)] if hops else fixed)
    return Capabilities(status, powers=powers, channels=channels, **out)


@dataclass(frozen=True)
class TagRead:
    """One TagReportData: NaN / 0 where the report does not carry a field."""

    epc: str
    antenna: int = 0
    peak_rssi: float = math.nan
    channel: int = 0
    first_seen_us: int = 0
    phase: float = math.nan
    doppler_hz: float = math.nan


def _tag_read(value: bytes) -> TagRead:
    fields: dict = {}
    impinj_rssi = None
    for kind, v in params(value):
        if kind == TV_EPC_96:
            fields['epc'] = v.hex().upper()
        elif kind == P_EPC_DATA:
            (bits,) = _unpack('!H', v)
            raw = v[2:2 + (bits + 7) // 8]
            if len(raw) * 8 < bits:
                raise Malformed('EPCData shorter than its bit count')
            fields['epc'] = raw.hex().upper()
        elif kind == TV_ANTENNA_ID:
            fields['antenna'] = _unpack('!H', v)[0]
        elif kind == TV_PEAK_RSSI:
            fields['peak_rssi'] = float(_unpack('!b', v)[0])
        elif kind == TV_CHANNEL_INDEX:
            fields['channel'] = _unpack('!H', v)[0]
        elif kind == TV_FIRST_SEEN_UTC:
            fields['first_seen_us'] = _unpack('!Q', v)[0]
        elif kind == P_CUSTOM:
            vendor, sub = _unpack('!II', v)
            if vendor != IMPINJ:
                continue
            if sub == IMPINJ_RF_PHASE_ANGLE:
                steps = _unpack('!H', v, 8)[0]
                fields['phase'] = math.tau * (steps % IMPINJ_PHASE_STEPS) / IMPINJ_PHASE_STEPS
            elif sub == IMPINJ_PEAK_RSSI:
                impinj_rssi = _unpack('!h', v, 8)[0] / 100.0
            elif sub == IMPINJ_RF_DOPPLER:
                fields['doppler_hz'] = _unpack('!h', v, 8)[0] / IMPINJ_DOPPLER_SCALE
    if 'epc' not in fields:
        raise Malformed('TagReportData without an EPC')
    if impinj_rssi is not None:
        fields['peak_rssi'] = impinj_rssi  # finer than PeakRSSI's whole dBm
    return TagRead(**fields)


def tag_reads(body: bytes) -> list[TagRead]:
    """The TagReportData of an RO_ACCESS_REPORT body (other parameters skipped)."""
    return [_tag_read(v) for kind, v in params(body) if kind == P_TAG_REPORT_DATA]


@dataclass(frozen=True)
class ReaderEvent:
    """What a READER_EVENT_NOTIFICATION says (the parts a client acts on)."""

    timestamp_us: int = 0
    connection_attempt: int | None = None
    connection_closed: bool = False
    exception: str = ''
    antenna_event: tuple[int, int] | None = None
    rospec_event: tuple[int, int] | None = None


def reader_event(body: bytes) -> ReaderEvent:
    """Decode a READER_EVENT_NOTIFICATION body."""
    out: dict = {}
    for kind, value in params(body):
        if kind != P_READER_EVENT_NOTIFICATION_DATA:
            continue
        for k2, v2 in params(value):
            if k2 == P_UTC_TIMESTAMP:
                out['timestamp_us'] = _unpack('!Q', v2)[0]
            elif k2 == P_CONNECTION_ATTEMPT_EVENT:
                out['connection_attempt'] = _unpack('!H', v2)[0]
            elif k2 == P_CONNECTION_CLOSE_EVENT:
                out['connection_closed'] = True
            elif k2 == P_READER_EXCEPTION_EVENT:
                out['exception'] = _string(v2, 0)[0]
            elif k2 == P_ANTENNA_EVENT:
                out['antenna_event'] = _unpack('!BH', v2)[::-1]
            elif k2 == P_ROSPEC_EVENT:
                kind3, spec, _ = _unpack('!BII', v2)
                out['rospec_event'] = (spec, kind3)
    return ReaderEvent(**out)


def nearest_power(powers: dict[int, float], dbm: float) -> tuple[int, float] | None:
    """The power table entry (index, dBm) nearest ``dbm``; None for an empty table."""
    if not powers:
        return None
    index = min(powers, key=lambda i: (abs(powers[i] - dbm), i))
    return index, powers[index]


__all__ = [n for n in dir() if not n.startswith('_') and n not in (
    'annotations', 'dataclass', 'field', 'math', 'struct', 'Iterator')]
