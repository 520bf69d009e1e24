"""The seam between the reader node and a reader: one read at one intensity and angle.

The node owns the sequencing (for each antenna angle, for each intensity); a backend only
answers "did the target answer at this transmit level, with the antenna at this angle?".
A backend never raises for a hardware fault during a read: it returns a failed
:class:`ReadResult`, because a failed read is not a "not found".
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import math
from typing import Protocol


class ReadStatus(enum.IntEnum):
    """Outcome of one read attempt; values match rfid_interfaces/msg/RfidRead."""

    OK = 0
    FAILED = 1


@dataclass(frozen=True)
class ReadResult:
    """One read: whether the target answered, and what the reader said about it."""

    status: ReadStatus
    found: bool = False
    epc: str = ''
    rssi: float = math.nan
    error: str = ''

    @classmethod
    def failed(cls, error: str) -> ReadResult:
        """A read that could not be made (device lost, timeout, refused power...)."""
        return cls(ReadStatus.FAILED, False, '', math.nan, error)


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
