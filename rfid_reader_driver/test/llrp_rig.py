"""Test rig of the LLRP backend: llrpkit's LLRPEmulator (MIT; real LLRP on a TCP socket) on
an event loop of its own thread, answering each inventory as the simulated reader's physics
says, and a TCP proxy between the backend and it that drops, silences or corrupts the link.

llrpkit is a test requirement (requirements/test.txt); tests that need it skip without it.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
import contextlib
import socket
import threading

import pytest

emulator = pytest.importorskip('llrpkit.emulator')
from llrpkit.protocol import messages, params  # noqa: E402

# The emulator's power table: index 1..21 is 10..30 dBm. ``PhysicsEmulator(quarter_db_to=)``
# replaces it by an Impinj-like table in 0.25 dB steps from 10 dBm.
EMULATOR_MIN_DBM = 10.0

# (port, dBm) -> (found, rssi dBm) of one inventory.
Answer = Callable[[int, float], tuple[bool, float]]


class PhysicsEmulator(emulator.LLRPEmulator):
    """The emulator, its tag population set at each START_ROSPEC from ``answer`` for the
    ROSpec's antenna and power: the tag ``epc`` is in the field exactly when the physics
    says the read finds it (one draw per inventory, as a read is one draw)."""

    def __init__(self, epc: str, answer: Answer | None = None,
                 quarter_db_to: float | None = None, **kwargs) -> None:
        super().__init__(tags=[], **kwargs)
        self.epc = bytes.fromhex(epc)
        self.answer = answer
        self.starts = 0
        self.step = 1.0
        if quarter_db_to is not None:
            self.step = 0.25
            self.top = float(quarter_db_to)

    def _capabilities_response(self):
        response = super()._capabilities_response()
        if self.step != 1.0:
            uhf = response.regulatory_capabilities.uhf_band_capabilities
            count = round((self.top - EMULATOR_MIN_DBM) / self.step) + 1
            uhf.transmit_power_level_table_entrys = [
                params.TransmitPowerLevelTableEntry(
                    index=i, transmit_power_value=round(100 * (EMULATOR_MIN_DBM
                                                               + (i - 1) * self.step)))
                for i in range(1, count + 1)]
        return response

    async def _handle_message(self, msg) -> None:
        if isinstance(msg, messages.START_ROSPEC) and self.answer is not None:
            self.starts += 1
            entry = self._rospecs.get(msg.ro_spec_id)
            self.tags = []
            if entry is not None:
                port, dbm = _port_and_power(entry[0], self.step)
                found, rssi = self.answer(port, dbm)
                if found:
                    # The emulator hides a tag weaker than -42 dBm - power: keep it visible.
                    self.tags = [emulator.EmulatedTag(epc=self.epc, antennas=(port,),
                                                      rssi_dbm=max(rssi, -41.0 - dbm))]
        await super()._handle_message(msg)


def _port_and_power(spec: params.ROSpec, step: float) -> tuple[int, float]:
    for sp in spec.spec_parameters:
        if isinstance(sp, params.AISpec):
            port = int(sp.antenna_ids[0])
            for inv in sp.inventory_parameter_specs:
                for cfg in inv.antenna_configurations:
                    if cfg.rf_transmitter is not None:
                        index = int(cfg.rf_transmitter.transmit_power)
                        return port, EMULATOR_MIN_DBM + (index - 1) * step
            return port, 30.0
    raise AssertionError('ROSpec without an AISpec')


class Loop:
    """An asyncio loop on a thread of its own (the emulator's)."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()

    def run(self, coro, timeout: float = 10.0):
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    def close(self) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(timeout=5.0)


class Proxy:
    """TCP between the backend (``port``) and the reader (``upstream``): ``silent`` drops the
    reader's bytes (the TCP link stays up), :meth:`inject` sends the backend bytes of its own,
    :meth:`cut` closes every connection and :attr:`refuse` closes new ones at once."""

    def __init__(self, upstream: int) -> None:
        self.upstream = upstream
        self.server = socket.create_server(('127.0.0.1', 0))
        self.port = self.server.getsockname()[1]
        self.silent = False
        self.refuse = False
        self.connections = 0
        self._pairs: list[tuple[socket.socket, socket.socket]] = []
        self._lock = threading.Lock()
        self._closed = False
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while not self._closed:
            try:
                client, _ = self.server.accept()
            except OSError:
                return
            if self.refuse:
                client.close()
                continue
            try:
                reader = socket.create_connection(('127.0.0.1', self.upstream), timeout=2.0)
            except OSError:
                client.close()
                continue
            reader.settimeout(None)
            with self._lock:
                self._pairs.append((client, reader))
                self.connections += 1
            threading.Thread(target=self._pump, args=(client, reader, False),
                             daemon=True).start()
            threading.Thread(target=self._pump, args=(reader, client, True),
                             daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket, from_reader: bool) -> None:
        with contextlib.suppress(OSError):
            while True:
                data = src.recv(65536)
                if not data:
                    break
                if from_reader and self.silent:
                    continue
                dst.sendall(data)
        for s in (src, dst):
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)
            s.close()

    def inject(self, data: bytes) -> None:
        """Send ``data`` to the backend on every open connection."""
        with self._lock:
            for client, _ in self._pairs:
                with contextlib.suppress(OSError):
                    client.sendall(data)

    def cut(self) -> None:
        """Close every connection now (a cable pulled, a reader rebooting)."""
        with self._lock:
            pairs, self._pairs = self._pairs, []
        for pair in pairs:
            for s in pair:
                with contextlib.suppress(OSError):
                    s.shutdown(socket.SHUT_RDWR)
                s.close()

    def close(self) -> None:
        self._closed = True
        self.cut()
        self.server.close()
