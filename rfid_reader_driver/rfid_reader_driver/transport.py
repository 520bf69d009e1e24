"""Byte transport to a reader over pyserial, with a bounded wait on every transaction.

``port`` is a device path (``/dev/ttyUSB0``) or any pyserial URL (``socket://host:port``,
``rfc2217://host:port``, ``loop://``), so networked serial servers work as well.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import math
import time
from typing import Any

import serial

from rfid_reader_driver.protocols.base import DecodeFault, Event, StreamDecoder


class TransportError(Exception):
    """The device cannot be opened, or an I/O error happened (device gone, port closed)."""


@dataclass
class Exchange:
    """What one transaction got back."""

    events: list[Event] = field(default_factory=list)
    done: bool = False
    timed_out: bool = False

    @property
    def messages(self) -> list[Event]:
        return [e for e in self.events if not isinstance(e, DecodeFault)]

    @property
    def faults(self) -> list[DecodeFault]:
        return [e for e in self.events if isinstance(e, DecodeFault)]


def _positive(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value <= 0:
        raise ValueError(f'{name} must be a positive finite number, got {value!r}')
    return float(value)


class SerialTransport:
    """A pyserial port opened on demand; every failure surfaces as :class:`TransportError`.

    Construction validates the settings (``ValueError``) but does not open the port.
    """

    def __init__(
        self,
        port: str,
        baudrate: int = 115200,
        *,
        poll_interval: float = 0.005,
        write_timeout: float = 0.5,
        idle_gap: float = 0.1,
        serial_factory: Callable[..., Any] = serial.serial_for_url,
    ) -> None:
        if not isinstance(port, str) or not port.strip():
            raise ValueError(f'port must be a device path or pyserial URL, got {port!r}')
        if isinstance(baudrate, bool) or not isinstance(baudrate, int) or baudrate <= 0:
            raise ValueError(f'baudrate must be a positive integer, got {baudrate!r}')
        self.port = port
        self.baudrate = baudrate
        self.poll_interval = _positive(poll_interval, 'poll_interval')
        self.write_timeout = _positive(write_timeout, 'write_timeout')
        # A reader sends a frame in one burst; a partial frame followed by this much silence
        # will never be completed. The gap must exceed a USB adapter's latency timer (16 ms on
        # FTDI) plus scheduling delays on a loaded host, or a frame split across two USB
        # transfers is flushed as truncated.
        self.idle_gap = _positive(idle_gap, 'idle_gap')
        self._factory = serial_factory
        self._serial: Any = None
        self.stale_bytes = 0

    @property
    def is_open(self) -> bool:
        return self._serial is not None

    def open(self) -> None:
        """Open the port (8N1); no-op when open."""
        if self._serial is not None:
            return
        try:
            self._serial = self._factory(
                self.port, baudrate=self.baudrate, bytesize=serial.EIGHTBITS,
                parity=serial.PARITY_NONE, stopbits=serial.STOPBITS_ONE,
                timeout=self.poll_interval, write_timeout=self.write_timeout)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise TransportError(f'cannot open {self.port}: {exc}') from exc

    def close(self) -> None:
        """Close the port; never raises."""
        port, self._serial = self._serial, None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass  # closing a vanished device must not turn into a second error

    def _require(self) -> Any:
        if self._serial is None:
            raise TransportError(f'{self.port} is not open')
        return self._serial

    def write(self, data: bytes) -> None:
        """Write all of ``data`` (bounded by ``write_timeout``)."""
        port = self._require()
        try:
            port.write(data)
            port.flush()
        except (serial.SerialException, OSError) as exc:
            self.close()
            raise TransportError(f'write to {self.port} failed: {exc}') from exc

    def read(self) -> bytes:
        """What has arrived, waiting at most ``poll_interval`` for the first byte."""
        port = self._require()
        try:
            return bytes(port.read(max(1, port.in_waiting)))
        except (serial.SerialException, OSError) as exc:
            self.close()
            raise TransportError(f'read from {self.port} failed: {exc}') from exc

    def discard_input(self) -> int:
        """Drop bytes that arrived before a request (late answers to an earlier one)."""
        port = self._require()
        try:
            waiting = port.in_waiting
            if waiting:
                port.reset_input_buffer()
        except (serial.SerialException, OSError) as exc:
            self.close()
            raise TransportError(f'{self.port} failed: {exc}') from exc
        self.stale_bytes += waiting
        return waiting

    def transact(
        self,
        request: bytes | None,
        decoder: StreamDecoder,
        until: Callable[[Event], bool],
        timeout: float,
        quiet: float | None = None,
    ) -> Exchange:
        """Send ``request`` and collect events until ``until(event)``, or ``timeout`` s pass.

        With ``quiet``, also stop once a message has arrived and the line then stayed silent
        for ``quiet`` s (answers with no terminating frame, such as a tag inventory).
        """
        timeout = _positive(timeout, 'timeout')
        if quiet is not None:
            quiet = _positive(quiet, 'quiet')
        result = Exchange()
        if request:
            self.discard_input()
            self.write(request)
        start = time.monotonic()
        last_rx = start

        def take(events: list[Event]) -> None:
            for event in events:
                result.events.append(event)
                if not result.done and until(event):
                    result.done = True

        while not result.done:
            now = time.monotonic()
            if now - start >= timeout:
                take(decoder.flush())
                result.timed_out = not result.done
                break
            chunk = self.read()
            now = time.monotonic()
            if chunk:
                last_rx = now
                take(decoder.feed(chunk))
                continue
            idle = now - last_rx
            if decoder.pending and idle >= self.idle_gap:
                take(decoder.flush())
            if quiet is not None and result.messages and idle >= quiet:
                break
        return result
