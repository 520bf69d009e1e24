"""What every reader protocol provides: its errors, its messages and a small interface.

A protocol module turns commands into bytes and a byte stream into messages. Decoders never
raise on input bytes: whatever arrives becomes either a message or a :class:`DecodeFault`
event, and every fault is counted. Only encoders raise, and only :class:`ProtocolError`
for arguments they cannot encode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


class ProtocolError(ValueError):
    """A command argument that the protocol cannot encode."""


# Fault kinds reported by decoders (DecodeFault.kind) and their counter names.
GARBAGE = 'garbage'
BAD_CHECKSUM = 'bad_checksum'
BAD_LENGTH = 'bad_length'
TRUNCATED = 'truncated'
BAD_PAYLOAD = 'bad_payload'
FAULT_KINDS = (GARBAGE, BAD_CHECKSUM, BAD_LENGTH, TRUNCATED, BAD_PAYLOAD)


@dataclass(frozen=True)
class TagNotification:
    """One tag answering an inventory."""

    rssi: float
    pc: int
    epc: str
    crc_ok: bool


@dataclass(frozen=True)
class ErrorResponse:
    """The reader reports a failed command; ``no_tag`` when an inventory found nothing."""

    code: int
    description: str
    no_tag: bool


@dataclass(frozen=True)
class PowerResponse:
    """The transmit power the reader says it uses (dBm)."""

    dbm: float


@dataclass(frozen=True)
class CommandAck:
    """A reader's status answer to a command (status 0 is success)."""

    command: int
    status: int

    @property
    def ok(self) -> bool:
        return self.status == 0


@dataclass(frozen=True)
class HardwareVersion:
    """A version/information string (hardware, software or manufacturer)."""

    info: int
    text: str


@dataclass(frozen=True)
class CommandFrame:
    """A host-to-reader command as seen on the wire (what an emulator receives)."""

    command: int
    params: bytes


@dataclass(frozen=True)
class UnknownFrame:
    """A well-formed frame this module has no typed message for."""

    frame_type: int
    command: int
    params: bytes


@dataclass(frozen=True)
class DecodeFault:
    """Bytes that did not make a frame; ``discarded`` bytes were dropped."""

    kind: str
    detail: str
    discarded: int = 0


Message = (
    TagNotification | ErrorResponse | PowerResponse | CommandAck | HardwareVersion
    | CommandFrame | UnknownFrame
)
Event = Message | DecodeFault


class StreamDecoder(Protocol):
    """Incremental decoder of a reader's byte stream."""

    counters: dict[str, int]

    def feed(self, data: bytes) -> list[Event]:
        """Consume bytes; return the messages and faults they complete. Never raises."""
        ...

    def flush(self) -> list[Event]:
        """The line went idle: settle any partial frame (truncated) and return what remains."""
        ...

    @property
    def pending(self) -> int:
        """Bytes held for an incomplete frame."""
        ...


class ReaderProtocol(Protocol):
    """The commands a backend needs, in one reader family's wire format."""

    name: str

    def new_decoder(self) -> StreamDecoder:
        ...

    def encode_inventory(self) -> bytes:
        ...

    def encode_set_power(self, dbm: float) -> bytes:
        ...

    def encode_get_power(self) -> bytes:
        ...

    def encode_hardware_version(self) -> bytes:
        ...

    def max_power_from_version(self, text: str) -> float | None:
        """The module's maximum transmit power if its version string tells it (dBm)."""
        ...
