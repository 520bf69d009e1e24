"""Assemble scans from individual reads, ROS-free, refusing reads that cannot be right.

Reads arrive one message at a time and may be lost, duplicated, reordered, corrupted or
interleaved with another scan. The assembler keeps one scan open at a time; a scan completes
when every read of the plan has arrived. A failed read fails its scan (a failed read is not a
"not found"); a scan that stops receiving reads times out. Every dropped read and every scan
that did not complete is counted by reason.

A read may carry the received signal strength (RSSI, dBm; NaN: none). It is only evidence
beside the read's found flag, so a value that cannot be right (infinite, outside what an
M100-style reader reports, or on a read that did not find the tag) is counted by reason in
:attr:`ScanAssembler.rssi_ignored` and left out (NaN in the scan), never a dropped read.

A found read names its tag (EPC): a scan carries the tags its found reads named, and
:class:`TagTracker` tells when the scans are of another tag than before (a new belief).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
import enum
import math

import numpy as np

from rfid_core.epc import MAX_EPC_CHARS
from rfid_core.sensor_model import ScanPlan

ANGLE_TOLERANCE = 1e-3  # rad; float32 on the wire
INTENSITY_TOLERANCE = 1e-3  # dB
# What a reader can report as RSSI (dBm): the M100's signed byte. A reader's RSSI is not a
# calibrated power, so the bound is the wire format's, not a physical one.
RSSI_RANGE_DBM = (-128.0, 127.0)


@dataclass(frozen=True)
class Read:
    """The fields of one RfidRead the localizer needs (stamp in seconds)."""

    scan_id: int
    index: int
    count: int
    intensity_db: float
    angle: float
    ok: bool
    found: bool
    stamp: float
    rssi: float = math.nan  # dBm; NaN: none
    epc: str = ''  # the tag a found read names ('' none)


@dataclass(frozen=True)
class Scan:
    """A complete scan: its code (shape plan.shape), when it was taken and the reads' RSSI
    (dBm, the code's shape, NaN where none; None: the scan carries no RSSI at all)."""

    scan_id: int
    code: np.ndarray
    start: float
    end: float
    rssi: np.ndarray | None = None
    tags: frozenset[str] = frozenset()  # the EPCs its found reads named (upper case)


def rssi_problem(rssi: float, found: bool) -> str | None:
    """Why a read's RSSI is left out (a counter name), or None: usable or NaN (none)."""
    try:
        v = float(rssi)
    except (TypeError, ValueError):
        return 'not_a_number'
    if math.isnan(v):
        return None
    if not math.isfinite(v):
        return 'non_finite'
    if not RSSI_RANGE_DBM[0] <= v <= RSSI_RANGE_DBM[1]:
        return 'out_of_range'
    if not found:
        return 'not_found'
    return None


class ScanAssembler:
    """Collects reads into scans; see the module docstring for the rules."""

    def __init__(self, plan: ScanPlan, timeout: float) -> None:
        if not (math.isfinite(timeout) and timeout > 0.0):
            raise ValueError(f'timeout must be finite and positive, got {timeout}')
        self.plan = plan
        self.timeout = timeout
        self._order = plan.read_order()
        self.dropped: Counter[str] = Counter()
        self.incomplete: Counter[str] = Counter()
        self.completed = 0
        self.rssi_ignored: Counter[str] = Counter()
        self._scan_id: int | None = None
        self._bits: dict[int, bool] = {}
        self._rssi: dict[int, float] = {}
        self._tags: set[str] = set()
        self._start = 0.0
        self._last = 0.0
        self._failed = False
        self._last_closed: int | None = None

    @property
    def open_scan(self) -> int | None:
        """The id of the scan being assembled, if any."""
        return self._scan_id

    def _drop(self, reason: str) -> None:
        self.dropped[reason] += 1

    def _close(self, reason: str | None) -> None:
        if reason is not None:
            self.incomplete[reason] += 1
        self._last_closed = self._scan_id
        self._scan_id = None
        self._bits = {}
        self._rssi = {}
        self._tags = set()
        self._failed = False

    def _check(self, read: Read) -> str | None:
        numbers = (read.intensity_db, read.angle, read.stamp)
        if not all(math.isfinite(v) for v in numbers):
            return 'non_finite'
        if read.count != self.plan.n_reads:
            return 'wrong_count'
        if not 0 <= read.index < read.count:
            return 'index_out_of_range'
        i_int, i_ang = self._order[read.index]
        if abs(read.intensity_db - self.plan.intensities_db[i_int]) > INTENSITY_TOLERANCE:
            return 'unknown_intensity'
        if abs(read.angle - self.plan.angles[i_ang]) > ANGLE_TOLERANCE:
            return 'unknown_angle'
        return None

    def add(self, read: Read) -> Scan | None:
        """Add one read; returns the scan it completes, if any."""
        reason = self._check(read)
        if reason:
            self._drop(reason)
            return None
        if self._scan_id is not None and read.scan_id != self._scan_id:
            if read.scan_id == self._last_closed or read.stamp < self._start:
                self._drop('late_or_mixed_scan')
                return None
            self._close('superseded')
        if self._scan_id is None:
            if read.scan_id == self._last_closed:
                self._drop('late_or_mixed_scan')
                return None
            self._scan_id = read.scan_id
            self._start = read.stamp
            self._last = read.stamp
        if read.index in self._bits:
            self._drop('duplicate')
            return None
        self._bits[read.index] = read.found
        if read.found and isinstance(read.epc, str) and read.epc.strip():
            self._tags.add(read.epc.strip().upper()[:MAX_EPC_CHARS])
        problem = rssi_problem(read.rssi, read.found)
        if problem is not None:
            self.rssi_ignored[problem] += 1
        elif not math.isnan(float(read.rssi)):
            self._rssi[read.index] = float(read.rssi)
        self._last = max(self._last, read.stamp)
        self._start = min(self._start, read.stamp)
        if not read.ok:
            self._failed = True
        if len(self._bits) < self.plan.n_reads:
            return None
        if self._failed:
            self._close('failed_reads')
            return None
        bits = [self._bits[i] for i in range(self.plan.n_reads)]
        code = self.plan.code_from_reads(bits)
        rssi = None
        if self._rssi:
            rssi = np.full(self.plan.shape, math.nan)
            for index, value in self._rssi.items():
                rssi[self._order[index]] = value
        scan = Scan(self._scan_id, code, self._start, self._last, rssi, frozenset(self._tags))
        self.completed += 1
        self._close(None)
        return scan

    def expire(self, now: float) -> bool:
        """Time out the open scan if its last read is older than the timeout."""
        if self._scan_id is not None and now - self._last > self.timeout:
            self._close('timeout')
            return True
        return False


class TagChange(enum.Enum):
    """What a scan's tags say of the tag the belief is about."""

    SAME = 'same'          # the tag of the scans before (or the first one named)
    NONE = 'none'          # no found read named a tag: nothing to go by
    CHANGED = 'changed'    # one tag, another than before: the belief is of the old one
    SEVERAL = 'several'    # reads of several tags in one scan: a reader set to any tag


class TagTracker:
    """Which tag the scans are of. A belief is one tag's: when a scan names another tag
    alone (the reader's target_epc changed, a new goal), the belief must start again."""

    def __init__(self) -> None:
        self.tag: str | None = None

    def observe(self, tags: frozenset[str]) -> TagChange:
        """The verdict on one scan's tags; the tracker follows a change."""
        if not tags:
            return TagChange.NONE
        if len(tags) > 1:
            return TagChange.SEVERAL
        tag = next(iter(tags))
        if self.tag is None or tag == self.tag:
            self.tag = tag
            return TagChange.SAME
        self.tag = tag
        return TagChange.CHANGED
