"""Scan sequencing, ROS-free: which read comes next, and what to do when a scan breaks.

A scan visits every (angle, intensity) pair of a :class:`ScanPlan` angle-major (the antenna
moves least). The node calls :meth:`Scanner.next_read` once per read period; a scan is only
started while the robot stands still, and a scan that sees the robot move is finished with
failed reads, so that the localizer never fuses reads taken from two poses.
"""

from __future__ import annotations

from dataclasses import dataclass

from rfid_core.sensor_model import ScanPlan


@dataclass(frozen=True)
class ReadSlot:
    """One read to make: its place in the scan and the pair it reads at."""

    scan_id: int
    index: int
    count: int
    i_intensity: int
    i_angle: int
    intensity_db: float
    angle: float


class Scanner:
    """Hands out the reads of successive scans."""

    def __init__(self, plan: ScanPlan, first_scan_id: int = 1) -> None:
        self.plan = plan
        self._order = plan.read_order()
        self._next_id = first_scan_id
        self._scan_id: int | None = None
        self._index = 0

    @property
    def in_scan(self) -> bool:
        """True between the first and the last read of a scan."""
        return self._scan_id is not None

    @property
    def scan_id(self) -> int | None:
        """The scan in progress, if any."""
        return self._scan_id

    def start(self) -> int:
        """Begin a new scan; returns its id. Refuses while a scan is in progress."""
        if self._scan_id is not None:
            raise RuntimeError('a scan is already in progress')
        self._scan_id = self._next_id
        self._next_id = self._next_id + 1 if self._next_id < 2**32 - 1 else 1
        self._index = 0
        return self._scan_id

    def next_read(self) -> ReadSlot | None:
        """The next read of the scan in progress, or None when there is none."""
        if self._scan_id is None:
            return None
        i_int, i_ang = self._order[self._index]
        slot = ReadSlot(self._scan_id, self._index, len(self._order), i_int, i_ang,
                        self.plan.intensities_db[i_int], self.plan.angles[i_ang])
        self._index += 1
        if self._index >= len(self._order):
            self._scan_id = None
        return slot

    def abort(self) -> list[ReadSlot]:
        """End the scan in progress now; returns its remaining reads (to publish as failed)."""
        rest = []
        while self._scan_id is not None:
            slot = self.next_read()
            if slot is not None:
                rest.append(slot)
        return rest
