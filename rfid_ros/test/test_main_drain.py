"""run_node's drain after a signal: a node with drain_progress handles what already reached it."""

from __future__ import annotations

import time

from rfid_ros import main


class FakeExecutor:
    """``queued`` messages handled one per spin at once, ``timers`` spins that run a timer
    (at once, no message), then nothing: a spin waits its timeout."""

    def __init__(self, queued: int, timers: tuple[int, ...] = ()) -> None:
        self.queued = queued
        self.timers = set(timers)
        self.spins = 0
        self.handled = 0

    def spin_once(self, timeout_sec: float) -> None:
        self.spins += 1
        if self.spins in self.timers:
            return
        if self.handled < self.queued:
            self.handled += 1
            return
        time.sleep(timeout_sec)


def test_the_queued_messages_are_handled_then_the_drain_ends():
    ex = FakeExecutor(queued=5, timers=(2, 4))
    main._drain(ex, lambda: ex.handled)
    assert ex.handled == 5
    # the five messages, the two timers, and one spin that waited for nothing
    assert ex.spins == 8


def test_a_node_without_drain_progress_is_not_spun():
    ex = FakeExecutor(queued=3)
    main._drain(ex, None)
    assert ex.spins == 0


def test_the_drain_is_bounded(monkeypatch):
    monkeypatch.setattr(main, 'DRAIN_LIMIT', 0.2)
    ex = FakeExecutor(queued=10**9)
    t0 = time.monotonic()
    main._drain(ex, lambda: ex.handled)
    assert time.monotonic() - t0 < 1.0 and ex.handled > 0
