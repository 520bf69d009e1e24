"""The seam between the reader node and a reader: one read at one intensity and angle.

The node owns the sequencing (for each antenna angle, for each intensity); a backend only
answers "did the target answer at this transmit level, with the antenna at this angle?".
A backend never raises for a hardware fault during a read: it returns a failed
:class:`ReadResult`, because a failed read is not a "not found".
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import enum
import math
from typing import Protocol


class ReadStatus(enum.IntEnum):
    """Outcome of one read attempt; values match rfid_interfaces/msg/RfidRead."""

    OK = 0
    FAILED = 1


@dataclass(frozen=True)
class ReadResult:
    """One read: whether the target answered, and what the reader said about it.

    Beyond ``found``/``epc``/``rssi`` a reader may report the antenna port (from 1; 0 when
    unknown), the transmit power (dBm), the answer's phase (rad, [0, 2 pi)), the channel
    (hop-table index from 1; 0 when unknown) and its frequency (Hz), the Doppler shift (Hz)
    and when it first saw the tag (``reader_time``: its clock mapped onto this machine's
    wall clock, ``time.time()`` seconds). NaN / 0 where the reader does not say.
    """

    status: ReadStatus
    found: bool = False
    epc: str = ''
    rssi: float = math.nan
    error: str = ''
    antenna_port: int = 0
    tx_power_dbm: float = math.nan
    phase: float = math.nan
    channel: int = 0
    frequency_hz: float = math.nan
    doppler_hz: float = math.nan
    reader_time: float = math.nan

    @classmethod
    def failed(cls, error: str) -> ReadResult:
        """A read that could not be made (device lost, timeout, refused power...)."""
        return cls(ReadStatus.FAILED, False, '', math.nan, error)

    def without_tag(self) -> ReadResult:
        """This read as a clean "not found": what the reader said about the tag dropped,
        what it said about the read itself (port, power) kept."""
        return replace(self, found=False, epc='', rssi=math.nan, phase=math.nan, channel=0,
                       frequency_hz=math.nan, doppler_hz=math.nan, reader_time=math.nan)


@dataclass
class BackendHealth:
    """What a backend reports for diagnostics."""

    connected: bool = True
    hardware: str = ''
    last_error: str = ''
    counters: dict[str, int] = field(default_factory=dict)


class ReaderBackend(Protocol):
    """A reader the node can scan with."""

    def read(self, intensity_db: float, angle: float) -> ReadResult:
        """Make one read at relative intensity ``intensity_db`` with the antenna at ``angle``.

        ``angle`` is the antenna's angle in the base frame (rad, REP 103). The node has
        already pointed the antenna there; backends with a fixed antenna ignore it.
        """
        ...

    def health(self) -> BackendHealth:
        """Current health for /diagnostics."""
        ...

    def close(self) -> None:
        """Release the device."""
        ...
