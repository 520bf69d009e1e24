"""An M100/QM100 reader emulated on a pseudo-terminal, with fault injection.

The emulator owns a pty pair and answers the M100 commands a backend uses (hardware version,
set/get power, single inventory, multi-poll and stop). Which tags answer an inventory is
decided by ``tags_for(power_dbm) -> [(epc_hex, rssi_dbm), ...]``.

:class:`ReaderTags` answers as a simulated reader would (a
:class:`~rfid_reader_driver.backend.ReadBackend` such as the simulated backend with a *truth*
reader that differs from the localizer's model, e.g. every read range 20 % longer): the
emulator then stands for a real reader that does not match its model, RSSI included.

Clients open :attr:`M100Emulator.path`, a symlink the emulator keeps pointing at the current
pty slave. :meth:`disconnect` closes the pty and removes the link (the device is gone);
:meth:`reconnect` opens a new pty (a new ``/dev/pts/N``) and re-points the link, so a client
that reopens the same path finds the reader again, like a udev ``/dev/serial/by-id`` link.

Run standalone: ``python -m rfid_reader_driver.emulator --tag E2003412:-55`` prints the path.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import dataclass
import enum
import errno
import fcntl
import logging
import math
import os
import random
import select
import signal
import sys
import tempfile
import termios
import threading
import time
import tty

import numpy as np

from rfid_reader_driver.backend import ReadStatus
from rfid_reader_driver.protocols import m100
from rfid_reader_driver.protocols.base import CommandFrame, ProtocolError

_LOG = logging.getLogger(__name__)

TagsFor = Callable[[float], Sequence[tuple[str, float]]]


class Fault(enum.StrEnum):
    """Faults that :meth:`M100Emulator.inject` applies to the next outgoing frames."""

    GARBAGE = 'garbage'            # random bytes before the frame
    BAD_CHECKSUM = 'bad_checksum'  # frame checksum flipped
    BAD_CRC = 'bad_crc'            # tag CRC wrong (tag notifications only)
    TRUNCATE = 'truncate'          # only the first half of the frame is sent
    DELAY = 'delay'                # frame sent ``delay_s`` late
    SILENCE = 'silence'            # frame not sent


class EmulatorError(RuntimeError):
    """The emulator cannot start (no pty available, link path unusable)."""


@dataclass(frozen=True)
class StaticTag:
    """A tag that answers whenever the power is at least ``min_power_dbm``."""

    epc: str
    rssi: float = -55.0
    min_power_dbm: float = 0.0


def static_tags(tags: Sequence[StaticTag]) -> TagsFor:
    """A ``tags_for`` from fixed tags with power thresholds."""
    def tags_for(power_dbm: float) -> list[tuple[str, float]]:
        return [(t.epc, t.rssi) for t in tags if power_dbm >= t.min_power_dbm]
    return tags_for


class ReaderTags:
    """A ``tags_for`` that answers as ``backend`` reads: the intensity is the power less
    ``offset_dbm`` (the reader node's ``serial.power_offset_dbm``), the antenna angle what
    ``angle()`` says (the pan unit's; None: not known yet).

    ``backend.read(intensity_db, angle)`` gives the answer (found, EPC, RSSI in dBm). A read
    the backend cannot make (an unknown pose, a power or angle outside its plan) answers
    nothing and counts in :attr:`unknown`. Called from the emulator's thread only.
    """

    def __init__(self, backend, offset_dbm: float,
                 angle: Callable[[], float | None]) -> None:
        if not callable(getattr(backend, 'read', None)) or not callable(angle):
            raise ValueError('backend must have a read method and angle must be callable')
        self.backend = backend
        self.offset_dbm = _number(offset_dbm, 'offset_dbm', -100.0, 100.0)
        self._angle = angle
        self.unknown = 0
        self.answered = 0

    def __call__(self, power_dbm: float) -> list[tuple[str, float]]:
        angle = self._angle()
        if angle is None:
            self.unknown += 1
            return []
        # the power comes back in 0.01 dBm steps: the plan's intensity to that resolution
        intensity = round(power_dbm - self.offset_dbm, 2)
        result = self.backend.read(intensity, angle)
        if result.status != ReadStatus.OK:
            self.unknown += 1
            return []
        if not result.found:
            return []
        self.answered += 1
        rssi = result.rssi if math.isfinite(result.rssi) else -128.0
        return [(result.epc, rssi)]


class PhysicalTags:
    """A ``tags_for`` that answers from a physical reader's link budget
    (:class:`rfid_sim.physical_reader.PhysicalReader`): the intensity is the power less
    ``offset_dbm``, the tag at ``tag_xy`` (world, m), the antenna where ``antenna_pose()``
    says (world x, y and the yaw its boresight looks along; None: not known yet, the read
    answers nothing and counts in :attr:`unknown`). Each read is one draw of the reader's
    links for the tag's range and angle off the boresight (its fades drawn there), the RSSI
    its reverse link in whole dBm. Called from the emulator's thread only.
    """

    def __init__(self, reader, tag_xy: tuple[float, float], epc: str, offset_dbm: float,
                 antenna_pose: Callable[[], tuple[float, float, float] | None],
                 seed: int = 0) -> None:
        if not callable(getattr(reader, 'sample_with_rssi', None)) or not callable(
                antenna_pose):
            raise ValueError('reader must be a physical reader and antenna_pose callable')
        self.reader = reader
        self.tag_xy = (_number(tag_xy[0], 'tag x', -1e4, 1e4),
                       _number(tag_xy[1], 'tag y', -1e4, 1e4))
        self.epc = epc
        self.offset_dbm = _number(offset_dbm, 'offset_dbm', -100.0, 100.0)
        self._pose = antenna_pose
        self._rng = np.random.default_rng(seed)
        angles = reader.plan.angles
        # the column read: the plan's angle nearest ahead (the tag is turned onto it)
        self._column = min(range(len(angles)), key=lambda j: abs(angles[j]))
        self.unknown = 0
        self.answered = 0

    def __call__(self, power_dbm: float) -> list[tuple[str, float]]:
        pose = self._pose()
        intensity = power_dbm - self.offset_dbm
        plan = self.reader.plan
        level = next((i for i, v in enumerate(plan.intensities_db)
                      if abs(v - intensity) < 0.006), None)
        if pose is None or level is None:
            self.unknown += 1
            return []
        x, y, yaw = pose
        dx, dy = self.tag_xy[0] - x, self.tag_xy[1] - y
        bearing = math.atan2(dy, dx) - yaw + plan.angles[self._column]
        r = math.hypot(dx, dy)
        found, rssi = self.reader.sample_with_rssi(np.array([r * math.cos(bearing)]),
                                                   np.array([r * math.sin(bearing)]),
                                                   self._rng)
        if not found[0, level, self._column]:
            return []
        self.answered += 1
        return [(self.epc, float(rssi[0, level, self._column]))]


def _number(value: object, name: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not low <= value <= high:
        raise ValueError(f'{name} must be a number in [{low}, {high}], got {value!r}')
    return float(value)


class M100Emulator:
    """An M100 reader on a pty, served by a background thread."""

    def __init__(
        self,
        tags_for: TagsFor | None = None,
        *,
        max_power_dbm: float = 26.0,
        hardware: str = 'M100 26dBm V1.0',
        power_dbm: float = 20.0,
        link_path: str | None = None,
        delay_s: float = 0.3,
        garbage_size: int = 12,
        seed: int = 0,
        line_baud: int | None = 115200,
        inventory_s: float = 0.0,
    ) -> None:
        if tags_for is not None and not callable(tags_for):
            raise ValueError('tags_for must be callable')
        self.max_power_dbm = _number(max_power_dbm, 'max_power_dbm', 0.0, 655.35)
        self._power = _number(power_dbm, 'power_dbm', 0.0, self.max_power_dbm)
        self.delay_s = _number(delay_s, 'delay_s', 0.0, 60.0)
        if isinstance(garbage_size, bool) or not isinstance(garbage_size, int) \
                or not 1 <= garbage_size <= 4096:
            raise ValueError(f'garbage_size must be an integer in [1, 4096], got {garbage_size!r}')
        m100.encode_version_response(hardware)  # validates the text
        self.hardware = hardware
        self.garbage_size = garbage_size
        if line_baud is not None and (isinstance(line_baud, bool) or not isinstance(line_baud, int)
                                      or line_baud <= 0):
            raise ValueError(f'line_baud must be a positive integer or None, got {line_baud!r}')
        # A pty moves bytes instantly; pacing replies at 10 bits a byte makes timings realistic.
        self.line_baud = line_baud
        # Time the RF side of one inventory round takes before the first answer.
        self.inventory_s = _number(inventory_s, 'inventory_s', 0.0, 10.0)
        self._tags_for = tags_for or (lambda power: [])
        self._rng = random.Random(seed)
        self._own_dir: str | None = None
        if link_path is None:
            self._own_dir = tempfile.mkdtemp(prefix='m100_emulator_')
            link_path = os.path.join(self._own_dir, 'reader')
        self.path = link_path
        self._lock = threading.RLock()
        self._master: int | None = None
        self._slave: int | None = None
        self._pty_name = ''
        self._decoder = m100.M100Decoder()
        self._outbox: list[tuple[float, bytes]] = []
        self._faults: dict[Fault, int] = {f: 0 for f in Fault}
        self._silent = False
        self._refuse: Callable[[float], bool] | None = None
        self._disconnect_countdown: int | None = None
        self._disconnect_when_sent = False
        self._disconnect_deadline = 0.0
        self._last_send = 0.0
        self._reply_not_before = 0.0
        self._multi_poll_rounds = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.stats: dict[str, int] = {
            'commands': 0, 'inventories': 0, 'power_sets': 0, 'power_refused': 0,
            'power_over_max': 0, 'tags_for_errors': 0, 'disconnects': 0, 'reconnects': 0,
            'dropped_bytes': 0, **{f'fault_{f.value}': 0 for f in Fault},
        }

    # Life cycle.

    def start(self) -> M100Emulator:
        with self._lock:
            if self._thread is not None:
                return self
            self._open_pty()
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name='m100-emulator', daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join(timeout=2.0)
        with self._lock:
            self._close_pty()
        if self._own_dir is not None:
            try:
                os.rmdir(self._own_dir)
            except OSError:
                pass
            self._own_dir = None

    def __enter__(self) -> M100Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # Observation and control (thread-safe).

    @property
    def pty_path(self) -> str:
        """The current pty slave (changes on every reconnect); empty while disconnected."""
        return self._pty_name

    @property
    def connected(self) -> bool:
        return self._master is not None

    @property
    def power_dbm(self) -> float:
        return self._power

    @property
    def silent(self) -> bool:
        return self._silent

    @silent.setter
    def silent(self, value: bool) -> None:
        self._silent = bool(value)

    def set_tags_for(self, tags_for: TagsFor) -> None:
        if not callable(tags_for):
            raise ValueError('tags_for must be callable')
        self._tags_for = tags_for

    def refuse_power(self, predicate: Callable[[float], bool] | None) -> None:
        """Ack matching power values but keep the old one, as some firmware does."""
        if predicate is not None and not callable(predicate):
            raise ValueError('predicate must be callable or None')
        self._refuse = predicate

    def inject(self, fault: Fault, count: int = 1) -> None:
        """Apply ``fault`` to the next ``count`` frames it applies to."""
        fault = Fault(fault)
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ValueError(f'count must be a non-negative integer, got {count!r}')
        with self._lock:
            self._faults[fault] += count

    def pending_faults(self) -> dict[Fault, int]:
        with self._lock:
            return dict(self._faults)

    def disconnect_after(self, commands: int) -> None:
        """Vanish once ``commands`` more commands have been answered (lost mid-scan)."""
        if isinstance(commands, bool) or not isinstance(commands, int) or commands < 0:
            raise ValueError(f'commands must be a non-negative integer, got {commands!r}')
        with self._lock:
            if commands == 0:
                self._disconnect_locked()
            else:
                self._disconnect_countdown = commands

    def disconnect(self) -> None:
        with self._lock:
            self._disconnect_locked()

    def reconnect(self) -> None:
        with self._lock:
            if self._master is None:
                self._open_pty()
                self.stats['reconnects'] += 1

    # Pty handling (under the lock).

    def _open_pty(self) -> None:
        try:
            master, slave = os.openpty()
        except OSError as exc:
            raise EmulatorError(f'cannot open a pty: {exc}') from exc
        tty.setraw(slave)  # binary frames must pass the line discipline untouched
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._pty_name = os.ttyname(slave)
        self._decoder.reset()
        self._outbox.clear()
        tmp = f'{self.path}.{os.getpid()}.tmp'
        try:
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self._pty_name, tmp)
            os.replace(tmp, self.path)
        except OSError as exc:
            self._close_pty()
            raise EmulatorError(f'cannot maintain link {self.path}: {exc}') from exc

    def _close_pty(self) -> None:
        # Not connected from before the device vanishes: a client that sees the pty close
        # must never find the emulator still connected.
        fds = (self._master, self._slave)
        self._master = self._slave = None
        for fd in fds:
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._pty_name = ''
        self._outbox.clear()
        self._multi_poll_rounds = 0
        try:
            if os.path.islink(self.path):
                os.unlink(self.path)
        except OSError:
            pass

    def _disconnect_locked(self) -> None:
        self._disconnect_countdown = None
        self._disconnect_when_sent = False
        if self._master is not None:
            self._close_pty()
            self.stats['disconnects'] += 1

    # The serving thread.

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                master = self._master
                if master is not None:
                    self._serve_once(master)
            if master is None:
                self._stop.wait(0.01)

    def _serve_once(self, master: int) -> None:
        try:
            wait = 0.005
            if self._outbox:
                wait = min(wait, max(0.0, self._outbox[0][0] - time.monotonic()))
            readable, _, _ = select.select([master], [], [], wait)
            if readable:
                data = os.read(master, 4096)
                for event in self._decoder.feed(data):
                    # A device about to vanish answers nothing more.
                    if isinstance(event, CommandFrame) and not self._disconnect_when_sent:
                        self._handle(event)
            if self._multi_poll_rounds > 0:
                self._multi_poll_rounds -= 1
                self._inventory_round()
            self._send_due(master)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EINTR, errno.EIO):
                _LOG.warning('emulator pty error: %s', exc)
        if self._disconnect_when_sent and not self._outbox:
            # Closing the master discards what the client has not read yet; a real device
            # that vanishes after answering has had its answer delivered.
            # The kernel moves pty data to the slave asynchronously, hence the short grace.
            now = time.monotonic()
            settled = now - self._last_send >= 0.02 and self._unread() == 0
            if settled or now > self._disconnect_deadline:
                self._disconnect_locked()

    def _unread(self) -> int:
        if self._slave is None:
            return 0
        try:
            raw = fcntl.ioctl(self._slave, termios.FIONREAD, b'\0\0\0\0')
        except OSError:
            return 0
        return int.from_bytes(raw, sys.byteorder)

    def _send_due(self, master: int) -> None:
        now = time.monotonic()
        while self._outbox and self._outbox[0][0] <= now:
            _, data = self._outbox.pop(0)
            self._last_send = now
            try:
                written = os.write(master, data)
                self.stats['dropped_bytes'] += len(data) - written
            except BlockingIOError:
                # Nobody is reading the pty: the bytes are lost, as on a real line.
                self.stats['dropped_bytes'] += len(data)

    def _take_fault(self, fault: Fault) -> bool:
        if self._faults[fault] > 0:
            self._faults[fault] -= 1
            self.stats[f'fault_{fault.value}'] += 1
            return True
        return False

    def _emit(self, frame: bytes, extra_delay: float = 0.0) -> None:
        if self._silent or self._take_fault(Fault.SILENCE):
            return
        if self._take_fault(Fault.BAD_CHECKSUM):
            frame = frame[:-2] + bytes((frame[-2] ^ 0xFF,)) + frame[-1:]
        if self._take_fault(Fault.TRUNCATE):
            frame = frame[:max(1, len(frame) // 2)]
        if self._take_fault(Fault.GARBAGE):
            frame = bytes(self._rng.randrange(256) for _ in range(self.garbage_size)) + frame
        due = max(time.monotonic(), self._reply_not_before) + extra_delay
        if self._take_fault(Fault.DELAY):
            due += self.delay_s
        if self._outbox:
            due = max(due, self._outbox[-1][0])  # keep the order
        if self.line_baud is not None:
            due += len(frame) * 10.0 / self.line_baud
        self._outbox.append((due, frame))

    def _handle(self, command: CommandFrame) -> None:
        self.stats['commands'] += 1
        self._reply_not_before = time.monotonic()
        if self.line_baud is not None:
            # The command itself took this long to arrive on a real line.
            self._reply_not_before += (len(command.params) + 7) * 10.0 / self.line_baud
        cmd, params = command.command, command.params
        if cmd == m100.CMD_HARDWARE_VERSION:
            info = params[0] if params else m100.INFO_HARDWARE
            text = {m100.INFO_HARDWARE: self.hardware, m100.INFO_SOFTWARE: 'V1.0',
                    m100.INFO_MANUFACTURER: 'EMULATED'}.get(info)
            self._emit(m100.encode_error(m100.ERR_COMMAND) if text is None
                       else m100.encode_version_response(text, info))
        elif cmd == m100.CMD_SET_POWER and len(params) == 2:
            self._set_power(int.from_bytes(params, 'big') / 100.0)
        elif cmd == m100.CMD_GET_POWER:
            self._emit(m100.encode_power_response(self._power))
        elif cmd == m100.CMD_SINGLE_POLL:
            self._inventory_round()
        elif cmd == m100.CMD_MULTI_POLL and len(params) == 3:
            self._multi_poll_rounds = int.from_bytes(params[1:], 'big')
        elif cmd == m100.CMD_STOP_MULTI_POLL:
            self._multi_poll_rounds = 0
            self._emit(m100.encode_ack(m100.CMD_STOP_MULTI_POLL))
        else:
            self._emit(m100.encode_error(m100.ERR_COMMAND))
        if self._disconnect_countdown is not None:
            self._disconnect_countdown -= 1
            if self._disconnect_countdown <= 0:
                self._disconnect_countdown = None
                self._disconnect_when_sent = True
                last_due = self._outbox[-1][0] if self._outbox else time.monotonic()
                self._disconnect_deadline = last_due + 1.0

    def _set_power(self, dbm: float) -> None:
        self.stats['power_sets'] += 1
        if dbm > self.max_power_dbm:
            self.stats['power_over_max'] += 1
            self._emit(m100.encode_ack(m100.CMD_SET_POWER, 0x01))
            return
        refuse = self._refuse
        if refuse is not None and refuse(dbm):
            self.stats['power_refused'] += 1
        else:
            self._power = dbm
        self._emit(m100.encode_ack(m100.CMD_SET_POWER))

    def _inventory_round(self) -> None:
        self.stats['inventories'] += 1
        try:
            frames = []
            for epc, rssi in self._tags_for(self._power):
                crc = None
                if self._faults[Fault.BAD_CRC] > 0:
                    pc_epc = ((len(epc) // 4) << 11).to_bytes(2, 'big') + bytes.fromhex(epc)
                    crc = m100.crc16_genibus(pc_epc) ^ 0x5A5A
                    self._take_fault(Fault.BAD_CRC)
                frames.append(m100.encode_tag_notification(epc, rssi, crc=crc))
        except (ProtocolError, ValueError, TypeError) as exc:
            self.stats['tags_for_errors'] += 1
            _LOG.warning('tags_for gave an unusable tag: %s', exc)
            frames = [m100.encode_error(m100.ERR_READ_FAILED)]
        except Exception:
            self.stats['tags_for_errors'] += 1
            _LOG.exception('tags_for raised')
            frames = [m100.encode_error(m100.ERR_READ_FAILED)]
        for i, frame in enumerate(frames or [m100.encode_error(m100.ERR_INVENTORY_FAILED)]):
            self._emit(frame, self.inventory_s if i == 0 else 0.0)


def _parse_tag(text: str) -> StaticTag:
    parts = text.split(':')
    try:
        tag = StaticTag(parts[0], *(float(p) for p in parts[1:3]))
        m100.encode_tag_notification(tag.epc, tag.rssi)
    except (ValueError, TypeError, ProtocolError) as exc:
        raise argparse.ArgumentTypeError(
            f'expected EPC_HEX[:RSSI[:MIN_POWER_DBM]], got {text!r}') from exc
    return tag


def main(argv: Sequence[str] | None = None) -> int:
    """Serve an emulated reader until interrupted; prints the path to open."""
    parser = argparse.ArgumentParser(description='Emulated M100/QM100 UHF RFID reader on a pty.')
    parser.add_argument('--link', help='stable symlink to maintain (default: a temp path)')
    parser.add_argument('--tag', action='append', type=_parse_tag, default=[],
                        help='EPC_HEX[:RSSI[:MIN_POWER_DBM]], repeatable')
    parser.add_argument('--max-power', type=float, default=26.0, help='dBm')
    parser.add_argument('--hardware', default=None, help="version string, e.g. 'M100 26dBm V1.0'")
    parser.add_argument('--power', type=float, default=20.0, help='initial power, dBm')
    args = parser.parse_args(argv)
    hardware = args.hardware or f'M100 {args.max_power:g}dBm V1.0'
    try:
        emulator = M100Emulator(
            static_tags(args.tag), max_power_dbm=args.max_power, hardware=hardware,
            power_dbm=min(args.power, args.max_power), link_path=args.link).start()
    except (ValueError, ProtocolError, EmulatorError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    print(emulator.path, emulator.pty_path, flush=True)
    try:
        done.wait()
    finally:
        emulator.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
