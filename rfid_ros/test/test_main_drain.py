"""run_node's drain after a signal: a node with drain_progress handles what already reached it."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from rfid_ros import main


class FakeClock:
    """``time.monotonic`` of rfid_ros.main, advanced only by the fake executor."""

    def __init__(self) -> None:
        self.now = 100.0

    def monotonic(self) -> float:
        return self.now


class FakeExecutor:
    """``queued`` messages handled one per spin at once, ``timers`` spins that run a timer
    (at once, no message), then nothing: a spin waits its whole timeout."""

    def __init__(self, clock: FakeClock, queued: int, timers: tuple[int, ...] = ()) -> None:
        self.clock = clock
        self.queued = queued
        self.timers = set(timers)
        self.spins = 0
        self.handled = 0

    def spin_once(self, timeout_sec: float) -> None:
        self.spins += 1
        self.clock.now += 1e-4  # a callback takes a little time
        if self.spins in self.timers:
            return
        if self.handled < self.queued:
            self.handled += 1
            return
        self.clock.now += timeout_sec


@pytest.fixture
def clock(monkeypatch) -> FakeClock:
    c = FakeClock()
    # only rfid_ros.main's clock: pytest's own timing keeps the real one
    monkeypatch.setattr(main, 'time', SimpleNamespace(monotonic=c.monotonic))
    return c


def test_the_queued_messages_are_handled_then_the_drain_ends(clock):
    ex = FakeExecutor(clock, queued=5, timers=(2, 4))
    main._drain(ex, lambda: ex.handled)
    assert ex.handled == 5
    # the five messages, the two timers, and one spin that waited for nothing
    assert ex.spins == 8


def test_a_node_without_drain_progress_is_not_spun(clock):
    ex = FakeExecutor(clock, queued=3)
    main._drain(ex, None)
    assert ex.spins == 0


def test_the_drain_is_bounded(clock):
    ex = FakeExecutor(clock, queued=10**9)
    start = clock.now
    main._drain(ex, lambda: ex.handled)
    assert 0 < ex.handled < 10**9
    assert clock.now - start == pytest.approx(main.DRAIN_LIMIT, abs=1e-3)
