"""MagicRF M100 / QM100 frame protocol (YRM100, JRD-100, JRD-4035, M5Stack UHF unit...).

Frame: ``BB | type | cmd | len_hi | len_lo | params[len] | checksum | 7E``; type 00 command,
01 response, 02 notification; the checksum is the low byte of the sum of type..last param
byte; multi-byte values are big-endian. A tag answering an inventory comes back as a
notification ``RSSI(1, signed dBm) | PC(2) | EPC(n) | CRC(2)``, n = ((PC >> 11) & 0x1F) * 2,
CRC = CRC-16/GENIBUS over PC + EPC.
"""

from __future__ import annotations

import math
import re

from rfid_reader_driver.protocols.base import (
    BAD_CHECKSUM,
    BAD_LENGTH,
    BAD_PAYLOAD,
    CommandAck,
    CommandFrame,
    DecodeFault,
    ErrorResponse,
    Event,
    GARBAGE,
    HardwareVersion,
    PowerResponse,
    ProtocolError,
    TagNotification,
    TRUNCATED,
    UnknownFrame,
)

HEADER = 0xBB
END = 0x7E
TYPE_COMMAND = 0x00
TYPE_RESPONSE = 0x01
TYPE_NOTIFICATION = 0x02

CMD_HARDWARE_VERSION = 0x03
CMD_SINGLE_POLL = 0x22
CMD_MULTI_POLL = 0x27
CMD_STOP_MULTI_POLL = 0x28
CMD_SET_POWER = 0xB6
CMD_GET_POWER = 0xB7
CMD_ERROR = 0xFF

INFO_HARDWARE = 0x00
INFO_SOFTWARE = 0x01
INFO_MANUFACTURER = 0x02

ERR_READ_FAILED = 0x09
ERR_WRITE_FAILED = 0x10
ERR_KILL_FAILED = 0x12
ERR_LOCK_FAILED = 0x13
ERR_INVENTORY_FAILED = 0x15
ERR_ACCESS_FAILED = 0x16
ERR_COMMAND = 0x17
ERR_FHSS_FAILED = 0x20

ERROR_DESCRIPTIONS = {
    ERR_READ_FAILED: 'read failed',
    ERR_WRITE_FAILED: 'write failed',
    ERR_KILL_FAILED: 'kill failed',
    ERR_LOCK_FAILED: 'lock failed',
    ERR_INVENTORY_FAILED: 'no tag answered',
    ERR_ACCESS_FAILED: 'access failed',
    ERR_COMMAND: 'command error',
    ERR_FHSS_FAILED: 'frequency hopping failure',
}

# Longest parameter block accepted. Inventory answers are under 70 bytes; memory reads can be
# longer. A larger declared length is taken for a false header in line noise.
MAX_PARAMS = 512
MAX_FRAME = MAX_PARAMS + 7
MAX_EPC_BYTES = 62  # the PC word count has 5 bits
_FEED_CHUNK = 4096

_DBM_PATTERN = re.compile(r'(\d+(?:\.\d+)?)\s*dBm', re.IGNORECASE)


def checksum(body: bytes) -> int:
    """Low byte of the sum of ``type..last param`` bytes."""
    return sum(body) & 0xFF


def crc16_genibus(data: bytes) -> int:
    """CRC-16/GENIBUS (the EPC Gen2 CRC): poly 0x1021, init 0xFFFF, xorout 0xFFFF."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc ^ 0xFFFF


def _check_byte(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 0xFF:
        raise ProtocolError(f'{name} must be an integer in [0, 255], got {value!r}')
    return value


def encode_frame(frame_type: int, command: int, params: bytes = b'') -> bytes:
    """One complete frame."""
    _check_byte(frame_type, 'frame type')
    _check_byte(command, 'command')
    if not isinstance(params, (bytes, bytearray)):
        raise ProtocolError(f'params must be bytes, got {type(params).__name__}')
    if len(params) > MAX_PARAMS:
        raise ProtocolError(f'params longer than {MAX_PARAMS} bytes: {len(params)}')
    body = bytes((frame_type, command, len(params) >> 8, len(params) & 0xFF)) + bytes(params)
    return bytes((HEADER,)) + body + bytes((checksum(body), END))


def _centi_dbm(dbm: object) -> int:
    if isinstance(dbm, bool) or not isinstance(dbm, (int, float)) or not math.isfinite(dbm):
        raise ProtocolError(f'power must be a finite number of dBm, got {dbm!r}')
    value = round(dbm * 100)
    if not 0 <= value <= 0xFFFF:
        raise ProtocolError(f'power {dbm} dBm is outside [0, 655.35] dBm')
    return value


# Commands (host to reader).

def encode_single_poll() -> bytes:
    """One inventory round: ``BB 00 22 00 00 22 7E``."""
    return encode_frame(TYPE_COMMAND, CMD_SINGLE_POLL)


def encode_multi_poll(count: int) -> bytes:
    """Repeated inventory rounds (reserved byte 0x22, then the round count)."""
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= 0xFFFF:
        raise ProtocolError(f'poll count must be an integer in [1, 65535], got {count!r}')
    return encode_frame(TYPE_COMMAND, CMD_MULTI_POLL, bytes((0x22, count >> 8, count & 0xFF)))


def encode_stop_multi_poll() -> bytes:
    return encode_frame(TYPE_COMMAND, CMD_STOP_MULTI_POLL)


def encode_set_power(dbm: float) -> bytes:
    """Set the transmit power; the wire value is dBm * 100."""
    value = _centi_dbm(dbm)
    return encode_frame(TYPE_COMMAND, CMD_SET_POWER, value.to_bytes(2, 'big'))


def encode_get_power() -> bytes:
    return encode_frame(TYPE_COMMAND, CMD_GET_POWER)


def encode_hardware_version(info: int = INFO_HARDWARE) -> bytes:
    return encode_frame(TYPE_COMMAND, CMD_HARDWARE_VERSION, bytes((_check_byte(info, 'info'),)))


# Replies (reader to host); the emulator speaks these.

def encode_tag_notification(
    epc: str, rssi: float, pc: int | None = None, crc: int | None = None
) -> bytes:
    """A tag's inventory answer; PC and CRC are derived unless given (to forge bad ones)."""
    if not isinstance(epc, str):
        raise ProtocolError(f'EPC must be a hex string, got {type(epc).__name__}')
    try:
        epc_bytes = bytes.fromhex(epc)
    except ValueError as exc:
        raise ProtocolError(f'EPC is not hex: {epc!r}') from exc
    if len(epc_bytes) % 2 or len(epc_bytes) > MAX_EPC_BYTES:
        raise ProtocolError(f'EPC must be a whole number of words, at most 31: {epc!r}')
    if isinstance(rssi, bool) or not isinstance(rssi, (int, float)) or not math.isfinite(rssi):
        raise ProtocolError(f'RSSI must be a finite number, got {rssi!r}')
    rssi_byte = max(-128, min(127, round(rssi))) & 0xFF
    if pc is None:
        pc = (len(epc_bytes) // 2) << 11
    if isinstance(pc, bool) or not isinstance(pc, int) or not 0 <= pc <= 0xFFFF:
        raise ProtocolError(f'PC must be a 16-bit integer, got {pc!r}')
    pc_epc = pc.to_bytes(2, 'big') + epc_bytes
    if crc is None:
        crc = crc16_genibus(pc_epc)
    if isinstance(crc, bool) or not isinstance(crc, int) or not 0 <= crc <= 0xFFFF:
        raise ProtocolError(f'CRC must be a 16-bit integer, got {crc!r}')
    params = bytes((rssi_byte,)) + pc_epc + crc.to_bytes(2, 'big')
    return encode_frame(TYPE_NOTIFICATION, CMD_SINGLE_POLL, params)


def encode_error(code: int) -> bytes:
    """An error response, e.g. 0x15 (no tag): ``BB 01 FF 00 01 15 16 7E``."""
    return encode_frame(TYPE_RESPONSE, CMD_ERROR, bytes((_check_byte(code, 'error code'),)))


def encode_ack(command: int, status: int = 0) -> bytes:
    return encode_frame(TYPE_RESPONSE, command, bytes((_check_byte(status, 'status'),)))


def encode_power_response(dbm: float) -> bytes:
    return encode_frame(TYPE_RESPONSE, CMD_GET_POWER, _centi_dbm(dbm).to_bytes(2, 'big'))


def encode_version_response(text: str, info: int = INFO_HARDWARE) -> bytes:
    if not isinstance(text, str):
        raise ProtocolError(f'version text must be a string, got {type(text).__name__}')
    try:
        raw = text.encode('ascii')
    except UnicodeEncodeError as exc:
        raise ProtocolError(f'version text must be ASCII: {text!r}') from exc
    return encode_frame(
        TYPE_RESPONSE, CMD_HARDWARE_VERSION, bytes((_check_byte(info, 'info'),)) + raw)


def max_power_from_version(text: str) -> float | None:
    """The module's rated power from a version string such as 'M100 26dBm V1.0'."""
    if not isinstance(text, str):
        return None
    match = _DBM_PATTERN.search(text)
    if match is None:
        return None
    value = float(match.group(1))
    return value if 0.0 < value <= 40.0 else None


def parse_frame(frame_type: int, command: int, params: bytes) -> Event:
    """Type a checked frame. Malformed payloads give a BAD_PAYLOAD fault, never an exception."""
    if frame_type == TYPE_COMMAND:
        return CommandFrame(command, params)
    if frame_type == TYPE_NOTIFICATION and command == CMD_SINGLE_POLL:
        return _parse_tag(params)
    if frame_type == TYPE_RESPONSE:
        if command == CMD_ERROR:
            if not params:
                return DecodeFault(BAD_PAYLOAD, 'error response without a code')
            code = params[0]
            return ErrorResponse(
                code, ERROR_DESCRIPTIONS.get(code, f'error 0x{code:02X}'),
                code == ERR_INVENTORY_FAILED)
        if command == CMD_GET_POWER:
            if len(params) != 2:
                return DecodeFault(BAD_PAYLOAD, f'power response of {len(params)} bytes')
            return PowerResponse(int.from_bytes(params, 'big') / 100.0)
        if command == CMD_HARDWARE_VERSION:
            if not params:
                return DecodeFault(BAD_PAYLOAD, 'version response without an info byte')
            text = params[1:].decode('ascii', 'replace').strip('\x00 \r\n')
            return HardwareVersion(params[0], text)
        if len(params) == 1:
            return CommandAck(command, params[0])
    return UnknownFrame(frame_type, command, params)


def _parse_tag(params: bytes) -> Event:
    if len(params) < 5:
        return DecodeFault(BAD_PAYLOAD, f'tag notification of {len(params)} bytes')
    pc = int.from_bytes(params[1:3], 'big')
    epc_len = ((pc >> 11) & 0x1F) * 2
    if 5 + epc_len != len(params):
        return DecodeFault(
            BAD_PAYLOAD, f'PC says {epc_len} EPC bytes, frame holds {len(params) - 5}')
    rssi = params[0] - 256 if params[0] >= 128 else params[0]
    pc_epc = params[1:3 + epc_len]
    crc = int.from_bytes(params[3 + epc_len:5 + epc_len], 'big')
    return TagNotification(
        float(rssi), pc, params[3:3 + epc_len].hex().upper(), crc == crc16_genibus(pc_epc))


class M100Decoder:
    """Streaming decoder; resynchronises on the next header byte after any fault.

    ``feed`` and ``flush`` never raise for any input bytes: what is not a frame becomes a
    :class:`DecodeFault` and is counted. The buffer never holds more than one frame's worth
    of bytes between calls.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.counters: dict[str, int] = {
            'frames': 0, 'garbage_bytes': 0, BAD_CHECKSUM: 0, BAD_LENGTH: 0, TRUNCATED: 0,
            BAD_PAYLOAD: 0, 'bad_crc': 0,
        }

    @property
    def pending(self) -> int:
        return len(self._buf)

    def reset(self) -> None:
        """Drop any partial frame (e.g. after reopening the port)."""
        self._buf.clear()

    def feed(self, data: bytes) -> list[Event]:
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise ProtocolError(f'feed() takes bytes, got {type(data).__name__}')
        data = bytes(data)
        events: list[Event] = []
        for start in range(0, len(data), _FEED_CHUNK):
            self._buf += data[start:start + _FEED_CHUNK]
            self._scan(events, final=False)
        return events

    def flush(self) -> list[Event]:
        events: list[Event] = []
        self._scan(events, final=True)
        return events

    def _fault(self, events: list[Event], kind: str, detail: str, discarded: int) -> None:
        if kind == GARBAGE:
            self.counters['garbage_bytes'] += discarded
        else:
            self.counters[kind] += 1
        events.append(DecodeFault(kind, detail, discarded))

    def _scan(self, events: list[Event], final: bool) -> None:
        buf = self._buf
        while buf:
            if buf[0] != HEADER:
                idx = buf.find(HEADER)
                skipped = len(buf) if idx < 0 else idx
                del buf[:skipped]
                self._fault(events, GARBAGE, f'{skipped} bytes outside a frame', skipped)
                continue
            if len(buf) >= 2 and buf[1] not in (TYPE_COMMAND, TYPE_RESPONSE, TYPE_NOTIFICATION):
                del buf[0]
                self._fault(events, GARBAGE, 'header with an unknown frame type', 1)
                continue
            if len(buf) < 5:
                if not final:
                    return
                del buf[0]
                self._fault(events, TRUNCATED, 'frame cut before its length', 1)
                continue
            length = (buf[3] << 8) | buf[4]
            if length > MAX_PARAMS:
                del buf[0]
                self._fault(events, BAD_LENGTH, f'declared length {length} > {MAX_PARAMS}', 1)
                continue
            total = length + 7
            if len(buf) < total:
                if not final:
                    return
                del buf[0]
                self._fault(events, TRUNCATED, f'frame cut at {len(buf) + 1}/{total} bytes', 1)
                continue
            if buf[total - 1] != END:
                # Usually a frame that lost bytes and ran into the next one.
                del buf[0]
                self._fault(events, TRUNCATED, 'no end marker where the length says', 1)
                continue
            if checksum(buf[1:total - 2]) != buf[total - 2]:
                del buf[0]
                self._fault(events, BAD_CHECKSUM, 'checksum mismatch', 1)
                continue
            frame_type, command = buf[1], buf[2]
            params = bytes(buf[5:total - 2])
            del buf[:total]
            event = parse_frame(frame_type, command, params)
            if isinstance(event, DecodeFault):
                self.counters[event.kind] += 1
            else:
                self.counters['frames'] += 1
                if isinstance(event, TagNotification) and not event.crc_ok:
                    self.counters['bad_crc'] += 1
            events.append(event)


class M100Protocol:
    """The :class:`ReaderProtocol` of M100/QM100 modules."""

    name = 'm100'

    def new_decoder(self) -> M100Decoder:
        return M100Decoder()

    def encode_inventory(self) -> bytes:
        return encode_single_poll()

    def encode_set_power(self, dbm: float) -> bytes:
        return encode_set_power(dbm)

    def encode_get_power(self) -> bytes:
        return encode_get_power()

    def encode_hardware_version(self) -> bytes:
        return encode_hardware_version(INFO_HARDWARE)

    def max_power_from_version(self, text: str) -> float | None:
        return max_power_from_version(text)
