"""A real reader behind the :class:`~rfid_reader_driver.backend.ReaderBackend` seam.

One read: set the transmit power for the requested intensity and read it back (some firmware
acks a value and keeps the old one), then poll single inventories until the target answers or
``attempts`` clean rounds said it did not. A corrupted or missing answer is never taken for
"not found": it is retried within a small budget, then the read is FAILED with the reason.
A lost device fails the read and is reopened later with bounded exponential backoff; the
backend never sleeps, so it never blocks the caller for the backoff.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import logging
import math
import threading
import time

from rfid_core.epc import normalise_epc
from rfid_reader_driver.backend import BackendHealth, ReadResult, ReadStatus
from rfid_reader_driver.protocols import get_protocol
from rfid_reader_driver.protocols.base import (
    BAD_CHECKSUM,
    BAD_PAYLOAD,
    CommandAck,
    DecodeFault,
    ErrorResponse,
    Event,
    HardwareVersion,
    PowerResponse,
    ReaderProtocol,
    TagNotification,
    TRUNCATED,
)
from rfid_reader_driver.transport import Exchange, SerialTransport, TransportError

_LOG = logging.getLogger(__name__)

# The lowest rated power among common M100 variants (20, 26, 30 dBm): safe when unknown.
DEFAULT_MAX_POWER_DBM = 20.0
# The highest rated power among them: a plan above it fits no module.
HIGHEST_MAX_POWER_DBM = 30.0
# The M100 has one antenna port; it reports no phase, channel, Doppler or timestamp per read.
M100_PORT = 1
# The M100 takes its power in 0.01 dBm units.
POWER_STEP_DBM = 0.01

IntensityMap = Mapping[float, float] | float | tuple[float, float]

# Faults after which the answer to the pending request will not come.
_LOST_ANSWER = (BAD_CHECKSUM, TRUNCATED, BAD_PAYLOAD)


@dataclass
class SerialBackendHealth(BackendHealth):
    """:class:`BackendHealth` plus the power limits in use (dBm)."""

    min_power_dbm: float = 0.0
    max_power_dbm: float = DEFAULT_MAX_POWER_DBM
    power_dbm: float = math.nan


class _Faulty(Exception):
    """An exchange whose answer was lost or unusable; retried within the read's budget."""


class _Refused(Exception):
    """The reader refused the power; retrying would not change its mind."""


def _finite(value: object, name: str, low: float = -math.inf, high: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not low <= value <= high:
        raise ValueError(f'{name} must be a finite number in [{low}, {high}], got {value!r}')
    return float(value)


def _count(value: object, name: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f'{name} must be an integer >= {low}, got {value!r}')
    return value


def _intensity_mapper(spec: IntensityMap) -> Callable[[float], float | None]:
    """dBm for an intensity (dB); None when a table has no entry for it."""
    if isinstance(spec, Mapping):
        if not spec:
            raise ValueError('intensity_to_dbm table is empty')
        table = {_finite(k, 'intensity'): _finite(v, 'power', 0.0, 655.35)
                 for k, v in spec.items()}

        def from_table(intensity: float) -> float | None:
            for key, dbm in table.items():
                if math.isclose(key, intensity, abs_tol=1e-6):
                    return dbm
            return None
        return from_table
    if isinstance(spec, tuple):
        if len(spec) != 2:
            raise ValueError('intensity_to_dbm tuple must be (offset_dbm, scale)')
        offset, scale = _finite(spec[0], 'offset_dbm'), _finite(spec[1], 'scale')
    else:
        offset, scale = _finite(spec, 'intensity_to_dbm offset'), 1.0
    return lambda intensity: offset + scale * intensity


def level_powers(intensities_db: Sequence[float], intensity_to_dbm: IntensityMap = 8.0
                 ) -> tuple[float | None, ...]:
    """The transmit power (dBm, in the M100's 0.01 dBm units) of every level of a scan plan;
    None for a level a table has no entry for. ValueError for a bad map."""
    to_dbm = _intensity_mapper(intensity_to_dbm)
    out: list[float | None] = []
    for i in intensities_db:
        dbm = to_dbm(_finite(i, 'intensity'))
        out.append(None if dbm is None else round(round(dbm / POWER_STEP_DBM) * POWER_STEP_DBM,
                                                  2))
    return tuple(out)


def power_plan_problem(intensities_db: Sequence[float], intensity_to_dbm: IntensityMap = 8.0,
                       max_power_dbm: float | None = None, min_power_dbm: float = 0.0
                       ) -> str | None:
    """Why the levels of a scan plan cannot be sent to the reader as they are, or None.

    Every level must map to a power within ``[min_power_dbm, max_power_dbm]`` (the ceiling:
    the parameter, else the highest rating of a common module, 30 dBm; the module's own
    rating is checked once it is known, at each read), and two levels must not map to one
    0.01 dBm step (they would be one read range read twice).
    """
    try:
        powers = level_powers(intensities_db, intensity_to_dbm)
    except ValueError as err:
        return str(err)
    ceiling = HIGHEST_MAX_POWER_DBM if max_power_dbm is None else float(max_power_dbm)
    for i, dbm in zip(intensities_db, powers, strict=True):
        if dbm is None:
            return f'no power configured for intensity {i:g} dB'
        if not min_power_dbm <= dbm <= ceiling:
            return (f"intensity {i:g} dB maps to {dbm:g} dBm, outside the reader's "
                    f'[{min_power_dbm:g}, {ceiling:g}] dBm: shift the power offset (the plan '
                    f'spans {max(intensities_db) - min(intensities_db):g} dB) or use fewer '
                    'levels')
    if len(set(powers)) != len(powers):
        pairs = dict(zip(intensities_db, powers, strict=True))
        return f'two intensities map to one power: {pairs}'
    return None


class SerialBackend:
    """An M100-family reader (or another registered protocol) on a serial port or URL.

    ``intensity_to_dbm`` is a table {intensity_db: dBm}, an offset (dBm = offset +
    intensity_db) or ``(offset_dbm, scale)``. ``intensities_db``: the scan plan's levels,
    when known: construction refuses a plan whose levels do not map to valid powers
    (:func:`power_plan_problem`), and a read whose power is above the module's own rating
    (known once connected) is refused rather than clamped (a clamped level reads at another
    range than the localizer believes). Construction raises ``ValueError`` for bad
    settings and never for an absent device. ``clock`` drives the reconnect backoff.

    Its reads block for as long as the exchanges take (``timeout`` each): the node makes them
    on a worker thread (``blocking_io``), and :meth:`health` never waits for one.
    """

    blocking_io = True

    def __init__(
        self,
        port: str,
        baudrate: int = 115200,
        target_epc: str = '',
        attempts: int = 3,
        intensity_to_dbm: IntensityMap = 8.0,
        timeout: float = 0.3,
        *,
        max_power_dbm: float | None = None,
        min_power_dbm: float = 0.0,
        power_tolerance_db: float = 0.5,
        retries: int = 2,
        inventory_quiet: float = 0.03,
        backoff_initial: float = 0.5,
        backoff_max: float = 30.0,
        protocol: str | ReaderProtocol = 'm100',
        clock: Callable[[], float] = time.monotonic,
        transport_factory: Callable[[str, int], SerialTransport] | None = None,
        intensities_db: Sequence[float] | None = None,
    ) -> None:
        self._target = normalise_epc(target_epc)
        self._attempts = _count(attempts, 'attempts', 1)
        self._retries = _count(retries, 'retries', 0)
        self._to_dbm = _intensity_mapper(intensity_to_dbm)
        self._timeout = _finite(timeout, 'timeout', 1e-3, 60.0)
        self._max_param = None if max_power_dbm is None \
            else _finite(max_power_dbm, 'max_power_dbm', 0.0, 655.35)
        self._min_power = _finite(min_power_dbm, 'min_power_dbm', 0.0, 655.35)
        if self._max_param is not None and self._max_param < self._min_power:
            raise ValueError('max_power_dbm is below min_power_dbm')
        self._tolerance = _finite(power_tolerance_db, 'power_tolerance_db', 0.0, 10.0)
        self._levels = None if intensities_db is None else tuple(intensities_db)
        if self._levels is not None:
            problem = power_plan_problem(self._levels, intensity_to_dbm, self._max_param,
                                         self._min_power)
            if problem:
                raise ValueError(f'scan plan: {problem}')
        self._quiet = _finite(inventory_quiet, 'inventory_quiet', 1e-3, 10.0)
        self._backoff_initial = _finite(backoff_initial, 'backoff_initial', 0.0, 3600.0)
        self._backoff_max = _finite(backoff_max, 'backoff_max', self._backoff_initial, 3600.0)
        self._protocol = get_protocol(protocol) if isinstance(protocol, str) else protocol
        if not callable(clock):
            raise ValueError('clock must be callable')
        self._clock = clock
        factory = transport_factory or (lambda p, b: SerialTransport(p, b))
        self._transport = factory(port, baudrate)
        self._decoder = self._protocol.new_decoder()
        self._lock = threading.RLock()
        self._closed = False
        self._connected = False
        self._ever_connected = False
        self._hardware = ''
        self._learnt_max: float | None = None
        self._power = math.nan
        self._backoff = self._backoff_initial
        self._next_connect = -math.inf
        self._last_error = ''
        # Why the device is not connected: the root cause, never a read's message about it.
        self._cause = ''
        self._counters: dict[str, int] = {
            'reads': 0, 'reads_found': 0, 'reads_failed': 0, 'timeouts': 0,
            'refused_power': 0, 'clamped_power': 0, 'reader_errors': 0, 'reconnects': 0,
            'connect_failures': 0, 'disconnects': 0, 'retried_exchanges': 0,
        }
        with self._lock:
            self._try_connect()

    # ReaderBackend.

    def read(self, intensity_db: float, angle: float) -> ReadResult:
        """One read at ``intensity_db``; the antenna is fixed, so ``angle`` is not used."""
        with self._lock:
            self._counters['reads'] += 1
            try:
                result = self._read(intensity_db)
            except TransportError as exc:
                self._lost(str(exc))
                result = ReadResult.failed(f'device lost: {exc}')
            except Exception as exc:
                _LOG.exception('unexpected error during a read')
                result = ReadResult.failed(f'internal error: {exc!r}')
            if result.status == ReadStatus.FAILED:
                self._counters['reads_failed'] += 1
                self._last_error = result.error
            elif result.found:
                self._counters['reads_found'] += 1
            return result

    def health(self) -> SerialBackendHealth:
        """Connection, hardware string, power limits and the fault/read counters.

        Never waits for a read in progress (the lock is held across its exchanges, up to
        seconds): each value is read whole (a dict copy is atomic), so a report taken during
        a read may be one read behind.
        """
        counters = dict(self._counters)
        counters.update(dict(self._decoder.counters))
        counters['stale_bytes'] = getattr(self._transport, 'stale_bytes', 0)
        return SerialBackendHealth(
            connected=self._connected, hardware=self._hardware,
            last_error=self._last_error, counters=counters,
            min_power_dbm=self._min_power, max_power_dbm=self.max_power_dbm,
            power_dbm=self._power)

    def reconnect(self) -> bool:
        """Reopen a lost device now if its backoff has passed; True when connected.

        The backend reopens the device within a read too; this lets a caller that makes no
        reads while the reader is lost (no scan starts then) give it its chance.
        """
        with self._lock:
            if self._closed:
                return False
            if self._connected:
                return True
            if self._clock() < self._next_connect:
                return False
            return self._try_connect()

    @property
    def target(self) -> str:
        """The EPC the reads look for (normalised hex; '' = any tag)."""
        return self._target

    def set_target(self, epc: str) -> None:
        """Look for tag ``epc`` from the next read on ('' = any tag); ValueError if not hex."""
        target = normalise_epc(epc)
        with self._lock:
            self._target = target

    def close(self) -> None:
        """Release the port; later reads fail with 'backend closed'."""
        with self._lock:
            self._closed = True
            self._connected = False
            self._transport.close()

    # Internals.

    @property
    def max_power_dbm(self) -> float:
        """The power ceiling: the parameter, else the module's rating, else 20 dBm."""
        if self._max_param is not None:
            return self._max_param
        return self._learnt_max if self._learnt_max is not None else DEFAULT_MAX_POWER_DBM

    def _try_connect(self) -> bool:
        try:
            self._transport.open()
        except TransportError as exc:
            self._counters['connect_failures'] += 1
            self._schedule_reconnect(str(exc))
            return False
        self._decoder.reset()
        self._connected = True
        if self._ever_connected:
            self._counters['reconnects'] += 1
        self._ever_connected = True
        self._backoff = self._backoff_initial
        self._power = math.nan
        try:
            self._query_version()
        except TransportError as exc:
            self._lost(str(exc))
            return False
        return True

    def _schedule_reconnect(self, reason: str) -> None:
        self._last_error = reason
        self._cause = reason
        self._next_connect = self._clock() + self._backoff
        self._backoff = min(self._backoff * 2.0, self._backoff_max)

    def _lost(self, reason: str) -> None:
        self._transport.close()
        if self._connected:
            self._counters['disconnects'] += 1
        self._connected = False
        self._schedule_reconnect(reason)

    def _exchange(
        self, request: bytes, until: Callable[[Event], bool], quiet: float | None = None
    ) -> Exchange:
        def stop(event: Event) -> bool:
            return until(event) or (isinstance(event, DecodeFault) and event.kind in _LOST_ANSWER)
        return self._transport.transact(request, self._decoder, stop, self._timeout, quiet)

    def _fail_exchange(self, what: str, exchange: Exchange) -> _Faulty:
        if exchange.timed_out and not exchange.events:
            self._counters['timeouts'] += 1
            return _Faulty(f'{what}: no answer within {self._timeout:g} s')
        if exchange.timed_out and not exchange.messages:
            self._counters['timeouts'] += 1
        kinds = sorted({f.kind for f in exchange.faults}) or ['unexpected answer']
        return _Faulty(f'{what}: {", ".join(kinds)}')

    def _query_version(self) -> None:
        exchange = self._exchange(
            self._protocol.encode_hardware_version(),
            lambda e: isinstance(e, (HardwareVersion, ErrorResponse)))
        for event in exchange.messages:
            if isinstance(event, HardwareVersion):
                self._hardware = event.text
                self._learnt_max = self._protocol.max_power_from_version(event.text)
                return
        if exchange.timed_out and not exchange.events:
            self._counters['timeouts'] += 1
        self._last_error = 'hardware version unknown; power limited to ' \
            f'{self.max_power_dbm:g} dBm'

    def _target_dbm(self, intensity_db: object) -> float:
        if isinstance(intensity_db, bool) or not isinstance(intensity_db, (int, float)) \
                or not math.isfinite(intensity_db):
            raise _Refused(f'invalid intensity {intensity_db!r}')
        dbm = self._to_dbm(float(intensity_db))
        if dbm is None:
            raise _Refused(f'no power configured for intensity {intensity_db:g} dB')
        clamped = min(max(dbm, self._min_power), self.max_power_dbm)
        if clamped != dbm and self._levels is not None:
            self._counters['refused_power'] += 1
            raise _Refused(f'intensity {intensity_db:g} dB needs {dbm:g} dBm, outside the '
                           f"reader's [{self._min_power:g}, {self.max_power_dbm:g}] dBm")
        if clamped != dbm:
            self._counters['clamped_power'] += 1
        return clamped

    def _read(self, intensity_db: float) -> ReadResult:
        if self._closed:
            return ReadResult.failed('backend closed')
        if not self._connected:
            wait = self._next_connect - self._clock()
            if wait > 0:
                return ReadResult.failed(
                    f'not connected ({self._cause}); next attempt in {wait:.2f} s')
            if not self._try_connect():
                return ReadResult.failed(f'not connected: {self._cause}')
        if not self._hardware:
            self._query_version()
        budget = self._retries
        try:
            dbm = self._target_dbm(intensity_db)
            while True:
                try:
                    self._set_power(dbm)
                    break
                except _Faulty as exc:
                    budget -= 1
                    if budget < 0:
                        return ReadResult.failed(str(exc))
                    self._counters['retried_exchanges'] += 1
            clean = 0
            while clean < self._attempts:
                try:
                    tag = self._inventory()
                except _Faulty as exc:
                    budget -= 1
                    if budget < 0:
                        return ReadResult.failed(str(exc))
                    self._counters['retried_exchanges'] += 1
                    continue
                if tag is not None:
                    return ReadResult(ReadStatus.OK, True, tag.epc, tag.rssi,
                                      antenna_port=M100_PORT, tx_power_dbm=self._power)
                clean += 1
        except _Refused as exc:
            return ReadResult.failed(str(exc))
        return ReadResult(ReadStatus.OK, False, antenna_port=M100_PORT,
                          tx_power_dbm=self._power)

    def _set_power(self, dbm: float) -> None:
        # The power reported (diagnostics, each read's tx_power_dbm) stays the last one read
        # back until this one is: a report taken during the exchange shows no gap; a failed
        # exchange leaves it unknown.
        try:
            exchange = self._exchange(
                self._protocol.encode_set_power(dbm),
                lambda e: isinstance(e, (CommandAck, ErrorResponse)))
            answer = next((m for m in exchange.messages
                           if isinstance(m, (CommandAck, ErrorResponse))), None)
            if answer is None:
                raise self._fail_exchange(f'set power {dbm:g} dBm', exchange)
            if isinstance(answer, ErrorResponse) or not answer.ok:
                self._counters['refused_power'] += 1
                detail = answer.description if isinstance(answer, ErrorResponse) \
                    else f'status {answer.status}'
                raise _Refused(f'reader refused power {dbm:g} dBm ({detail})')
            exchange = self._exchange(
                self._protocol.encode_get_power(),
                lambda e: isinstance(e, (PowerResponse, ErrorResponse)))
            reply = next((m for m in exchange.messages
                          if isinstance(m, (PowerResponse, ErrorResponse))), None)
            if reply is None:
                raise self._fail_exchange('read back power', exchange)
            if isinstance(reply, ErrorResponse):
                self._counters['reader_errors'] += 1
                raise _Faulty(f'read back power: {reply.description}')
        except Exception:
            self._power = math.nan
            raise
        self._power = reply.dbm
        if abs(reply.dbm - dbm) > self._tolerance:
            self._counters['refused_power'] += 1
            raise _Refused(f'reader kept {reply.dbm:g} dBm after being set to {dbm:g} dBm')

    def _is_target(self, event: Event) -> bool:
        return isinstance(event, TagNotification) and event.crc_ok \
            and (not self._target or event.epc == self._target)

    def _inventory(self) -> TagNotification | None:
        """The target's answer, None for a clean 'not there'; _Faulty otherwise."""
        exchange = self._exchange(
            self._protocol.encode_inventory(),
            lambda e: self._is_target(e) or isinstance(e, ErrorResponse), quiet=self._quiet)
        tags = [m for m in exchange.messages if isinstance(m, TagNotification)]
        for tag in tags:
            if self._is_target(tag):
                return tag
        errors = [m for m in exchange.messages if isinstance(m, ErrorResponse)]
        if not tags and errors and all(e.no_tag for e in errors):
            # The reader only says 'no tag' when nothing answered: noise around it is harmless.
            return None
        if any(not t.crc_ok for t in tags):
            raise _Faulty('inventory: tag answer with a bad CRC')
        if any(not e.no_tag for e in errors):
            self._counters['reader_errors'] += 1
            raise _Faulty(f'inventory: {next(e for e in errors if not e.no_tag).description}')
        lost = [f for f in exchange.faults if f.kind in _LOST_ANSWER]
        if lost or (not errors and not tags):
            raise self._fail_exchange('inventory', exchange)
        return None
