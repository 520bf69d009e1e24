"""Test doubles of the reader core's world: a scripted backend and a base that obeys turns."""

from __future__ import annotations

from collections.abc import Callable, Iterable
import math

from rfid_reader_driver.arbitration import Command, MOVE
from rfid_reader_driver.backend import BackendHealth, ReadResult, ReadStatus
from rfid_reader_driver.reader_core import (
    Action,
    PointAntenna,
    Problem,
    PublishRead,
    ReaderCore,
    TurnBase,
)

EPC = 'E28011606000020663A1B2C3'


class FakeBackend:
    """Answers every read with ``answer(intensity_db, angle)``; optionally reconnectable."""

    def __init__(self, answer: Callable[[float, float], ReadResult] | None = None,
                 connected: bool = True, reconnects: bool = False) -> None:
        self.answer = answer or (lambda i, a: ReadResult(ReadStatus.OK, i >= 6.0,
                                                         EPC if i >= 6.0 else '', -50.0))
        self.connected = connected
        self.reads: list[tuple[float, float]] = []
        self.reconnect_calls = 0
        self.last_error = '' if connected else 'cannot open /dev/ttyUSB0'
        if reconnects:
            self.reconnect = self._reconnect
        self.come_back = False

    def _reconnect(self) -> bool:
        self.reconnect_calls += 1
        if self.come_back:
            self.connected = True
        return self.connected

    def read(self, intensity_db: float, angle: float) -> ReadResult:
        self.reads.append((intensity_db, angle))
        return self.answer(intensity_db, angle)

    def health(self) -> BackendHealth:
        return BackendHealth(connected=self.connected, hardware='fake',
                             last_error=self.last_error)

    def close(self) -> None:
        pass


class Log:
    """Every action the core returned, by kind."""

    def __init__(self) -> None:
        self.actions: list[Action] = []

    def add(self, actions: Iterable[Action]) -> list[Action]:
        actions = list(actions)
        self.actions += actions
        return actions

    def of(self, kind: type) -> list:
        return [a for a in self.actions if isinstance(a, kind)]

    @property
    def reads(self) -> list[PublishRead]:
        return self.of(PublishRead)

    def problems(self, counter: str) -> list[Problem]:
        return [p for p in self.of(Problem) if p.counter == counter]


class Base:
    """A base that executes the core's turns at once, echoes them on 'cmd_motion' (the core
    receives its own commands too) and reports odometry standing still."""

    def __init__(self, core: ReaderCore, log: Log, yaw: float = 0.3, obey: bool = True) -> None:
        self.core = core
        self.log = log
        self.yaw = yaw
        self.obey = obey
        self.turns: list[TurnBase] = []
        log.add(core.on_odom(yaw, (0.0, 0.0, 0.0)))

    def step(self, now: float) -> list[Action]:
        """One tick of the core, then the base's answer to what it commanded."""
        actions = self.log.add(self.core.tick(now))
        for a in actions:
            if isinstance(a, TurnBase):
                self.turns.append(a)
                self.log.add(self.core.on_command(
                    Command(MOVE, now, a.heading, 0.0, a.duration, a.scan_id, a.reason), now))
                if self.obey:
                    self.yaw = math.remainder(self.yaw + a.heading, math.tau)
                self.log.add(self.core.on_odom(self.yaw, (0.0, 0.0, 0.0)))
        return actions


def answer_pan(core: ReaderCore, log: Log, now: float) -> list[Action]:
    """One tick; a pan unit answering every command with the commanded angle."""
    actions = log.add(core.tick(now))
    for a in actions:
        if isinstance(a, PointAntenna):
            log.add(core.on_antenna(a.angle))
    return actions
