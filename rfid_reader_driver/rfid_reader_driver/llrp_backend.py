"""An LLRP reader (Impinj Speedway / R700, Zebra FX, ...) behind the
:class:`~rfid_reader_driver.backend.ReaderBackend` seam, with a small client of its own
(:mod:`rfid_reader_driver.protocols.llrp`).

The connection: TCP to the reader (port 5084), its ConnectionAttemptEvent, then
GET_READER_CAPABILITIES (antennas, the transmit power table, the hop table),
IMPINJ_ENABLE_EXTENSIONS on an Impinj reader (phase, 0.01 dBm RSSI, Doppler), DELETE_ROSPEC
of every ROSpec left by an earlier client, and SET_READER_CONFIG asking for a KEEPALIVE every
``keepalive_interval``. A thread reads the socket: it answers each KEEPALIVE, hands responses
to the request waiting for them and tag reports to the read in progress. The link is dead when
nothing came from the reader for ``link_timeout`` (a keepalive is due well before), when the
reader closes it or a request goes unanswered for ``timeout``, or when its bytes cannot be
framed; the client then closes the socket and connects again on its own, after
``backoff_initial`` doubling up to ``backoff_max``.

One read, at an intensity and an antenna angle: the angle's antenna port (``ports``: mount
angle -> port; a single port takes every angle, as a fixed antenna does) and the power table
entry of ``power_offset_dbm + intensity`` (refused when the table has none within
``power_tolerance_db``). The inventory job is one ROSpec (id :data:`ROSPEC_ID`, one AISpec on
that port at that power, reporting every tag as it is seen), replaced only when the port or
power changes; the read starts it, collects the reports for up to ``dwell`` s (less once the
target answered) and stops it. The STOP_ROSPEC answer proves the reader was listening, so only
then may a read be "not found"; a dead link, an unanswered or refused request, or a report
that could not be decoded during the read make it FAILED with the reason, never "not found".
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
import logging
import math
import socket
import threading
import time

from rfid_core.epc import normalise_epc
from rfid_core.settings import freeze_sequences, setting, validate
from rfid_reader_driver.backend import BackendHealth, ReadResult, ReadStatus
from rfid_reader_driver.protocols import llrp

_LOG = logging.getLogger(__name__)

LLRP_PORT = 5084
ROSPEC_ID = 0x52464944  # 'RFID': an id no other client of the reader is likely to use
# Angles (rad) this close are one mount angle.
ANGLE_MATCH = 1e-3
_MANUFACTURERS = {llrp.IMPINJ: 'Impinj', 10642: 'Zebra', 161: 'Motorola'}


@dataclass(frozen=True)
class LlrpSettings:
    """The reader node's ``llrp.*`` parameters (read at configure)."""

    host: str = setting('', 'llrp: host name or address of the reader (needed with backend '
                        'llrp).', read_only=True)
    port: int = setting(LLRP_PORT, 'llrp: TCP port of the reader.', 1, 65535, read_only=True)
    power_offset_dbm: float = setting(
        18.0, "llrp: transmit power (dBm) at relative intensity 0 dB (dBm = offset + "
        "intensity), taken from the reader's power table (0.25 dB steps on an Impinj).",
        -100.0, 100.0, read_only=True)
    ports: tuple[int, ...] = setting(
        (1,), 'llrp: the antenna ports in use (numbered from 1). One port: every read on it '
        '(pointing none, pan or base). With pointing ports: one per scan angle, mounted at '
        'llrp.port_angles.', 1, 65535, read_only=True)
    port_angles: tuple[float, ...] = setting(
        (0.0,), 'llrp: mount angle of each of llrp.ports (rad in the base frame, CCW '
        'positive): with pointing ports a scan angle reads on the port mounted there.',
        -math.pi, math.pi, read_only=True)
    dwell: float = setting(0.05, 'llrp: longest inventory of one read (s); a read ends '
                           'sooner once the target answered.', 0.001, 10.0, read_only=True)
    timeout: float = setting(1.0, 'llrp: time for the reader to answer a request (s); no '
                             'answer drops the link.', 0.01, 60.0, read_only=True)
    keepalive_interval: float = setting(
        0.25, 'llrp: the reader sends a KEEPALIVE this often (s).', 0.05, 60.0, read_only=True)
    link_timeout: float = setting(
        1.0, 'llrp: nothing from the reader for this long (s) and the link is dead: closed, '
        'reads failed, and connected again. Longer than llrp.keepalive_interval.', 0.1, 600.0,
        read_only=True)
    power_tolerance_db: float = setting(
        0.2, "llrp: a level's power may be this far from the reader's nearest table entry "
        '(dB); further, its reads fail (refused).', 0.01, 10.0, read_only=True)
    impinj_extensions: bool = setting(
        True, 'llrp: on an Impinj reader, ask for its phase, 0.01 dBm RSSI and Doppler per '
        'read.', read_only=True)

    def __post_init__(self) -> None:
        validate(self)
        freeze_sequences(self)
        if any(isinstance(p, bool) or int(p) != p for p in self.ports):
            raise ValueError(f'llrp.ports must be integers, got {list(self.ports)}')
        if len(self.ports) != len(self.port_angles):
            raise ValueError(f'llrp.ports ({len(self.ports)}) and llrp.port_angles '
                             f'({len(self.port_angles)}) must be as long')
        if len(set(self.ports)) != len(self.ports):
            raise ValueError(f'llrp.ports lists a port twice: {list(self.ports)}')
        if self.link_timeout <= self.keepalive_interval:
            raise ValueError('llrp.link_timeout must be longer than llrp.keepalive_interval')

    def port_by_angle(self) -> dict[float, int]:
        """Mount angle -> port."""
        return {float(a): int(p) for a, p in zip(self.port_angles, self.ports, strict=True)}

    def missing_angles(self, angles: tuple[float, ...]) -> list[float]:
        """The scan angles no port is mounted at."""
        mounts = self.port_by_angle()
        return [a for a in angles
                if not any(abs(math.remainder(m - a, math.tau)) <= ANGLE_MATCH for m in mounts)]


@dataclass
class LlrpHealth(BackendHealth):
    """:class:`BackendHealth` plus the reader's antennas and power range (dBm)."""

    antennas: int = 0
    min_power_dbm: float = math.nan
    max_power_dbm: float = math.nan
    power_dbm: float = math.nan


class _Lost(Exception):
    """The link died under a request."""


class _Refused(Exception):
    """The reader answered a request with an error status."""


# The node's defaults (llrp.* parameters) are the library's: one place for each.
_DEFAULTS = LlrpSettings()


def _positive(value: object, name: str, high: float = 3600.0) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not 0.0 < value <= high:
        raise ValueError(f'{name} must be a finite number in (0, {high:g}], got {value!r}')
    return float(value)


def port_map(ports: Mapping[float, int]) -> dict[float, int]:
    """``ports`` checked: mount angle (rad) -> antenna port (1..65535); ValueError."""
    out: dict[float, int] = {}
    for angle, port in ports.items():
        if isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 2**16:
            raise ValueError(f'antenna port must be an integer in [1, 65535], got {port!r}')
        if isinstance(angle, bool) or not isinstance(angle, (int, float)) \
                or not math.isfinite(angle):
            raise ValueError(f'mount angle must be a finite number, got {angle!r}')
        out[float(angle)] = port
    if len(set(out.values())) != len(out):
        raise ValueError(f'two mount angles share an antenna port: {out}')
    return out


class LlrpBackend:
    """A reader speaking LLRP at ``host:port``.

    ``ports``: one port for every angle (a fixed antenna, or one the base or a pan unit
    turns), or mount angle (rad, base frame) -> antenna port (``pointing: ports``).
    ``power_offset_dbm``: dBm at intensity 0 dB.
    Construction raises ValueError for bad settings, never for an absent reader; it waits up
    to ``connect_wait`` s for the first connection attempt (a configure then finds it
    connected when the reader is there, and fails at once when it is not).
    ``clock`` is the monotonic clock of the link watch (tests pass their own only with
    care: the socket timeouts are real).
    """

    blocking_io = True

    def __init__(
        self,
        host: str,
        port: int = LLRP_PORT,
        target_epc: str = '',
        power_offset_dbm: float = _DEFAULTS.power_offset_dbm,
        *,
        ports: int | Mapping[float, int] = 1,
        dwell: float = _DEFAULTS.dwell,
        timeout: float = _DEFAULTS.timeout,
        keepalive_interval: float = _DEFAULTS.keepalive_interval,
        link_timeout: float = _DEFAULTS.link_timeout,
        power_tolerance_db: float = _DEFAULTS.power_tolerance_db,
        backoff_initial: float = 0.1,
        backoff_max: float = 1.0,
        connect_wait: float = 2.0,
        impinj_extensions: bool = _DEFAULTS.impinj_extensions,
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
    ) -> None:
        if not isinstance(host, str) or not host.strip():
            raise ValueError('host must not be empty')
        if isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 2**16:
            raise ValueError(f'port must be an integer in [1, 65535], got {port!r}')
        self._address = (host.strip(), port)
        self._target = normalise_epc(target_epc)
        if isinstance(power_offset_dbm, bool) or not isinstance(power_offset_dbm, (int, float)) \
                or not math.isfinite(power_offset_dbm):
            raise ValueError(f'power_offset_dbm must be finite, got {power_offset_dbm!r}')
        self._offset = float(power_offset_dbm)
        if isinstance(ports, Mapping):
            self._ports, self._single = port_map(ports), None
        else:
            self._ports, self._single = {}, next(iter(port_map({0.0: ports}).values()))
        self._dwell = _positive(dwell, 'dwell', 10.0)  # as llrp.dwell's range
        self._timeout = _positive(timeout, 'timeout', 60.0)
        self._keepalive = _positive(keepalive_interval, 'keepalive_interval', 60.0)
        self._link_timeout = _positive(link_timeout, 'link_timeout', 600.0)
        if self._link_timeout <= self._keepalive:
            raise ValueError('link_timeout must be longer than keepalive_interval')
        self._tolerance = _positive(power_tolerance_db, 'power_tolerance_db', 10.0)
        self._backoff_initial = _positive(backoff_initial, 'backoff_initial')
        self._backoff_max = _positive(backoff_max, 'backoff_max')
        if self._backoff_max < self._backoff_initial:
            raise ValueError('backoff_max is below backoff_initial')
        self._impinj = bool(impinj_extensions)
        self._clock = clock
        self._wall = wall

        self._lock = threading.RLock()       # one read at a time
        self._send_lock = threading.Lock()   # a read's request and a KEEPALIVE_ACK, whole
        self._state = threading.Condition()  # the link's state, responses, reports
        self._sock: socket.socket | None = None
        self._generation = 0
        self._connected = False
        self._closed = False
        self._last_rx = -math.inf
        self._next_id = 1
        self._answers: dict[int, llrp.Message] = {}
        self._collecting: list[llrp.TagRead] | None = None
        self._heard = False  # the target is among self._collecting
        self._report_fault = ''
        self._clock_offset = math.inf  # local wall - reader UTC, its running minimum
        self._caps: llrp.Capabilities | None = None
        self._attempt: int | None = None
        # (link generation, port, power index) of the ROSpec on the reader.
        self._loaded: tuple[int, int, int] | None = None
        self._power = math.nan
        self._hardware = ''
        self._last_error = ''
        self._cause = 'not connected yet'
        self._counters: dict[str, int] = {
            'reads': 0, 'reads_found': 0, 'reads_failed': 0, 'keepalives': 0,
            'connects': 0, 'connect_failures': 0, 'disconnects': 0, 'link_timeouts': 0,
            'request_timeouts': 0, 'malformed': 0, 'reader_errors': 0, 'refused_power': 0,
            'tag_reports': 0,
        }
        self._attempted = False  # the first connection attempt is over
        self._thread = threading.Thread(target=self._run, name='llrp-link', daemon=True)
        self._thread.start()
        deadline = self._clock() + float(connect_wait)
        with self._state:
            while not self._attempted and not self._closed and self._clock() < deadline:
                self._state.wait(0.05)

    # --- ReaderBackend ---

    def read(self, intensity_db: float, angle: float) -> ReadResult:
        """One inventory at ``intensity_db`` on the port of ``angle`` (see the module)."""
        with self._lock:
            self._counters['reads'] += 1
            try:
                result = self._read(intensity_db, angle)
            except _Lost as exc:
                result = ReadResult.failed(f'link lost: {exc}')
            except _Refused as exc:
                # The ROSpec may be left running or half made: the next read makes it anew.
                self._loaded = None
                result = ReadResult.failed(str(exc))
            except Exception as exc:
                self._loaded = None
                _LOG.exception('unexpected error during a read')
                result = ReadResult.failed(f'internal error: {exc!r}')
            if result.status == ReadStatus.FAILED:
                self._counters['reads_failed'] += 1
                self._last_error = result.error
            elif result.found:
                self._counters['reads_found'] += 1
            return result

    def health(self) -> LlrpHealth:
        """Connection, the reader's identity, power range and counters (never waits)."""
        caps = self._caps
        powers = list(caps.powers.values()) if caps else []
        return LlrpHealth(
            connected=self._connected, hardware=self._hardware,
            last_error=self._last_error if self._connected else self._cause,
            counters=dict(self._counters), antennas=caps.max_antennas if caps else 0,
            min_power_dbm=min(powers) if powers else math.nan,
            max_power_dbm=max(powers) if powers else math.nan, power_dbm=self._power)

    def reconnect(self) -> bool:
        """True when connected; the link thread reconnects on its own."""
        return self._connected

    @property
    def target(self) -> str:
        """The EPC the reads look for ('' = any tag)."""
        return self._target

    def set_target(self, epc: str) -> None:
        """Look for ``epc`` from the next read on ('' = any tag); ValueError if not hex."""
        self._target = normalise_epc(epc)

    def close(self) -> None:
        """CLOSE_CONNECTION (best effort) and stop the link thread."""
        with self._state:
            if self._closed:
                return
            self._closed = True
            sock = self._sock
        if sock is not None and self._connected:
            try:
                self._send(sock, llrp.close_connection(self._take_id()))
            except OSError:
                pass
        self._drop('backend closed', count=False)
        self._thread.join(timeout=2.0)

    # --- the read ---

    def port_for(self, angle: float) -> int | None:
        """The antenna port of ``angle``: the single port, or the one mounted there."""
        if self._single is not None:
            return self._single
        for mount, port in self._ports.items():
            if abs(math.remainder(mount - angle, math.tau)) <= ANGLE_MATCH:
                return port
        return None

    def _read(self, intensity_db: float, angle: float) -> ReadResult:
        if self._closed:
            return ReadResult.failed('backend closed')
        if not self._connected:
            return ReadResult.failed(f'not connected: {self._cause}')
        if isinstance(intensity_db, bool) or not isinstance(intensity_db, (int, float)) \
                or not math.isfinite(intensity_db) or not isinstance(angle, (int, float)) \
                or not math.isfinite(angle):
            return ReadResult.failed(f'invalid read {intensity_db!r} dB at {angle!r} rad')
        port = self.port_for(float(angle))
        if port is None:
            return ReadResult.failed(f'no antenna port mounted at {angle:.4f} rad')
        caps = self._caps
        if caps is not None and caps.max_antennas and port > caps.max_antennas:
            return ReadResult.failed(f"antenna port {port} beyond the reader's "
                                     f'{caps.max_antennas}')
        wanted = self._offset + float(intensity_db)
        entry = llrp.nearest_power(caps.powers if caps else {}, wanted)
        if entry is None or abs(entry[1] - wanted) > self._tolerance:
            self._counters['refused_power'] += 1
            return ReadResult.failed(f'no transmit power within {self._tolerance:g} dB of '
                                     f"{wanted:g} dBm in the reader's table")
        index, dbm = entry
        generation = self._generation
        if self._loaded != (generation, port, index):
            self._load(port, index, generation)
        self._power = dbm
        with self._state:
            self._collecting = []
            self._heard = False
            self._report_fault = ''
        try:
            self._request(llrp.rospec_command(llrp.START_ROSPEC, 0, ROSPEC_ID), 'START_ROSPEC')
            deadline = self._clock() + self._dwell
            with self._state:
                # Each report is looked at once, as it comes (_on_report); a bad one ends
                # the read too.
                while self._clock() < deadline and self._generation == generation \
                        and not self._heard and not self._report_fault:
                    self._state.wait(max(0.0, deadline - self._clock()))
            self._request(llrp.rospec_command(llrp.STOP_ROSPEC, 0, ROSPEC_ID), 'STOP_ROSPEC')
        finally:
            with self._state:
                tags, self._collecting = self._collecting or [], None
                fault = self._report_fault
        if self._generation != generation:
            raise _Lost(self._cause)
        if fault:
            return ReadResult.failed(f'tag report unreadable: {fault}')
        tag = next((t for t in tags if self._is_target(t.epc)), None)
        if tag is None:
            return ReadResult(ReadStatus.OK, False, antenna_port=port, tx_power_dbm=dbm)
        return self._result(tag, port, dbm)

    def _result(self, tag: llrp.TagRead, port: int, dbm: float) -> ReadResult:
        channels = self._caps.channels if self._caps else ()
        frequency = channels[tag.channel - 1] if 0 < tag.channel <= len(channels) else math.nan
        seen = math.nan
        if tag.first_seen_us and math.isfinite(self._clock_offset):
            seen = tag.first_seen_us * 1e-6 + self._clock_offset
        return ReadResult(ReadStatus.OK, True, tag.epc, tag.peak_rssi,
                          antenna_port=tag.antenna or port, tx_power_dbm=dbm, phase=tag.phase,
                          channel=tag.channel, frequency_hz=frequency,
                          doppler_hz=tag.doppler_hz, reader_time=seen)

    def _is_target(self, epc: str) -> bool:
        return not self._target or epc == self._target

    def _load(self, port: int, index: int, generation: int) -> None:
        """Replace the ROSpec by one on ``port`` at power entry ``index``."""
        self._loaded = None
        self._request(llrp.rospec_command(llrp.DELETE_ROSPEC, 0, ROSPEC_ID), 'DELETE_ROSPEC',
                      check=False)
        impinj = self._impinj and self._caps is not None \
            and self._caps.manufacturer == llrp.IMPINJ
        self._request(llrp.add_rospec(0, llrp.rospec(ROSPEC_ID, port, index, impinj)),
                      'ADD_ROSPEC')
        self._request(llrp.rospec_command(llrp.ENABLE_ROSPEC, 0, ROSPEC_ID), 'ENABLE_ROSPEC')
        self._loaded = (generation, port, index)

    # --- requests ---

    def _send(self, sock: socket.socket, frame: bytes) -> None:
        with self._send_lock:
            sock.sendall(frame)

    def _take_id(self) -> int:
        with self._state:
            mid = self._next_id
            self._next_id = mid + 1 if mid < 2**32 - 1 else 1
            return mid

    def _request(self, frame: bytes, what: str, check: bool = True) -> llrp.Message:
        """Send ``frame`` (its id replaced by a fresh one) and wait for its answer; _Lost for
        a dead link or no answer within ``timeout``, _Refused for an error status."""
        mid = self._take_id()
        frame = frame[:6] + mid.to_bytes(4, 'big') + frame[10:]
        with self._state:
            sock, generation = self._sock, self._generation
        if sock is None:
            raise _Lost(self._cause)
        try:
            self._send(sock, frame)
        except OSError as exc:
            self._drop(f'send failed: {exc}', generation)
            raise _Lost(f'send failed: {exc}') from None
        deadline = self._clock() + self._timeout
        with self._state:
            while mid not in self._answers and self._generation == generation:
                left = deadline - self._clock()
                if left <= 0:
                    break
                self._state.wait(left)
            answer = self._answers.pop(mid, None)
        if answer is None:
            if self._generation == generation:
                self._counters['request_timeouts'] += 1
                self._drop(f'no answer to {what} within {self._timeout:g} s', generation)
            raise _Lost(self._cause)
        if answer.type == llrp.ERROR_MESSAGE or check:
            try:
                status = llrp.status_of(answer.body, 5 if answer.type == llrp.CUSTOM_MESSAGE
                                        else 0)
            except llrp.Malformed as exc:
                self._counters['malformed'] += 1
                raise _Refused(f'{what}: unreadable answer ({exc})') from None
            if not status.ok:
                self._counters['reader_errors'] += 1
                raise _Refused(f'{what} refused by the reader: status {status.code} '
                               f'{status.description}'.rstrip())
            if answer.type == llrp.ERROR_MESSAGE:
                raise _Refused(f'{what}: the reader answered ERROR_MESSAGE')
        return answer

    # --- the link thread ---

    def _run(self) -> None:
        """Connect, then wait for the link to die; again after the backoff."""
        backoff = self._backoff_initial
        while not self._closed:
            generation = self._connect()
            with self._state:
                self._attempted = True
                self._state.notify_all()
            if generation is not None:
                backoff = self._backoff_initial
                with self._state:
                    while not self._closed and self._generation == generation:
                        self._state.wait(0.5)
            else:
                self._counters['connect_failures'] += 1
            end = self._clock() + backoff
            with self._state:
                while not self._closed and self._clock() < end:
                    self._state.wait(end - self._clock())
            backoff = min(backoff * 2.0, self._backoff_max)

    def _connect(self) -> int | None:
        """Open the link and make the handshake; the link's generation, None on failure."""
        try:
            sock = socket.create_connection(self._address, timeout=self._timeout)
        except OSError as exc:
            self._cause = f'cannot connect to {self._address[0]}:{self._address[1]}: {exc}'
            return None
        sock.settimeout(0.1)
        with self._state:
            if self._closed:
                sock.close()
                return None
            self._sock = sock
            self._generation += 1
            generation = self._generation
            self._answers.clear()
            self._attempt = None
            self._clock_offset = math.inf
            self._last_rx = self._clock()
        threading.Thread(target=self._receive, args=(sock, generation), name='llrp-rx',
                         daemon=True).start()
        try:
            self._handshake()
        except (_Lost, _Refused, llrp.Malformed) as exc:
            self._drop(f'handshake failed: {exc}', count=False)
            return None
        with self._state:
            if self._generation != generation:
                return None
            self._connected = True
            self._counters['connects'] += 1
            self._state.notify_all()
        _LOG.info('LLRP reader connected: %s', self._hardware)
        return generation

    def _handshake(self) -> None:
        deadline = self._clock() + self._timeout
        with self._state:
            while self._attempt is None and self._sock is not None \
                    and self._clock() < deadline:
                self._state.wait(deadline - self._clock())
            attempt = self._attempt
        if attempt is None:
            raise _Lost('no ConnectionAttemptEvent from the reader')
        if attempt != llrp.CONNECTION_SUCCESS:
            raise _Refused(f'the reader refused the connection (status {attempt}: another '
                           'client holds it?)')
        answer = self._request(llrp.get_reader_capabilities(0), 'GET_READER_CAPABILITIES',
                               check=False)
        caps = llrp.capabilities(answer.body)
        if not caps.status.ok:
            raise _Refused(f'GET_READER_CAPABILITIES: status {caps.status.code}')
        if not caps.powers:
            raise _Refused('the reader reports no transmit power table')
        self._caps = caps
        maker = _MANUFACTURERS.get(caps.manufacturer, f'manufacturer {caps.manufacturer}')
        self._hardware = (f'{maker} model {caps.model}, firmware {caps.firmware}, '
                          f'{caps.max_antennas} antennas')
        if self._impinj and caps.manufacturer == llrp.IMPINJ:
            self._request(llrp.impinj_enable_extensions(0), 'IMPINJ_ENABLE_EXTENSIONS')
        self._request(llrp.rospec_command(llrp.DELETE_ROSPEC, 0, 0), 'DELETE_ROSPEC',
                      check=False)
        self._request(llrp.set_reader_config(0, round(self._keepalive * 1000)),
                      'SET_READER_CONFIG')

    def _receive(self, sock: socket.socket, generation: int) -> None:
        """Read one link's socket until it dies."""
        framer = llrp.Framer()
        while not self._closed and self._generation == generation:
            silent = self._clock() - self._last_rx
            if silent > self._link_timeout:
                self._counters['link_timeouts'] += 1
                self._drop(f'no message from the reader for {silent:.2f} s', generation)
                return
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            except OSError as exc:
                self._drop(f'receive failed: {exc}', generation)
                return
            if not data:
                self._drop('the reader closed the connection', generation)
                return
            self._last_rx = self._clock()
            try:
                messages = framer.feed(data)
            except llrp.Malformed as exc:
                self._counters['malformed'] += 1
                self._drop(f'unframeable bytes from the reader: {exc}', generation)
                return
            for msg in messages:
                self._dispatch(msg, sock)

    def _dispatch(self, msg: llrp.Message, sock: socket.socket) -> None:
        if msg.type == llrp.KEEPALIVE:
            self._counters['keepalives'] += 1
            try:
                self._send(sock, llrp.keepalive_ack(msg.id))
            except OSError as exc:
                self._drop(f'send failed: {exc}')
            return
        if msg.type == llrp.RO_ACCESS_REPORT:
            self._on_report(msg)
            return
        if msg.type == llrp.READER_EVENT_NOTIFICATION:
            self._on_event(msg)
            return
        with self._state:
            self._answers[msg.id] = msg
            if len(self._answers) > 64:  # answers nobody waits for any more
                self._answers.pop(next(iter(self._answers)))
            self._state.notify_all()

    def _on_report(self, msg: llrp.Message) -> None:
        received = self._wall()
        try:
            tags = llrp.tag_reads(msg.body)
        except llrp.Malformed as exc:
            self._counters['malformed'] += 1
            with self._state:
                if self._collecting is not None:
                    self._report_fault = str(exc)
                    self._state.notify_all()
            return
        self._counters['tag_reports'] += len(tags)
        with self._state:
            for t in tags:
                if t.first_seen_us:
                    self._clock_offset = min(self._clock_offset,
                                             received - t.first_seen_us * 1e-6)
            if self._collecting is not None:
                self._collecting.extend(tags)
                self._heard = self._heard or any(self._is_target(t.epc) for t in tags)
                self._state.notify_all()

    def _on_event(self, msg: llrp.Message) -> None:
        try:
            event = llrp.reader_event(msg.body)
        except llrp.Malformed:
            self._counters['malformed'] += 1
            return
        if event.exception:
            self._counters['reader_errors'] += 1
            self._last_error = f'reader exception: {event.exception}'
        if event.connection_attempt is not None:
            with self._state:
                self._attempt = event.connection_attempt
                self._state.notify_all()
        if event.connection_closed:
            self._drop('the reader closed the connection (ConnectionCloseEvent)')

    def _drop(self, reason: str, generation: int | None = None, count: bool = True) -> None:
        """The link is dead: close it (the link thread connects again). ``generation``: only
        when that link is still the current one."""
        with self._state:
            if generation is not None and generation != self._generation:
                return
            sock, self._sock = self._sock, None
            was = self._connected
            if was and count:
                # Counted before the link is seen down: a health report never shows a lost
                # link without its disconnect.
                self._counters['disconnects'] += 1
                self._last_error = reason
            self._connected = False
            self._generation += 1
            self._power = math.nan
            self._cause = reason
            self._state.notify_all()
        if sock is not None:
            try:
                sock.close()
            except OSError:
                pass
        if was and count:
            _LOG.warning('LLRP link lost: %s', reason)
