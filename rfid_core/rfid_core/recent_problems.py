"""How a node is doing now (ROS-free): problems within a recent window, per counter.

A node counts every input it dropped and every fault it survived; the counts stay as values,
but the level it reports must say how it is doing *now*: WARN while a problem was counted
within the last ``window`` seconds, the node's own level otherwise. Times are the node's clock
(simulated time in a simulation); a clock that jumps back (a restarted simulation) forgets
the problems "from the future" instead of warning forever.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

# Levels in the order of DiagnosticStatus (OK < WARN < ERROR < STALE).
OK, WARN, ERROR, STALE = 0, 1, 2, 3


@dataclass(frozen=True)
class Summary:
    """The level and message to report, and the problems of each counter in the window."""

    level: int
    message: str
    recent: dict[str, int]


class RecentProblems:
    """Times of the problems of each counter within the last ``window`` seconds."""

    def __init__(self, window: float = 10.0, keep: int = 1000) -> None:
        if isinstance(window, bool) or not isinstance(window, (int, float)) \
                or not math.isfinite(window) or window <= 0.0:
            raise ValueError(f'window must be a finite number > 0 (s), got {window!r}')
        self.window = float(window)
        # Bounded per counter: a flood of one problem must not grow without end; the count
        # in the window then says "at least keep".
        self._keep = max(1, int(keep))
        self._times: dict[str, deque[float]] = {}

    def note(self, counter: str, now: float) -> None:
        """A problem of ``counter`` at ``now`` (s); a non-finite time counts as no time."""
        if not isinstance(now, (int, float)) or not math.isfinite(now):
            return
        self._times.setdefault(str(counter), deque(maxlen=self._keep)).append(float(now))

    def recent(self, now: float) -> dict[str, int]:
        """Problems of each counter within ``[now - window, now]`` (older ones are forgotten)."""
        if not isinstance(now, (int, float)) or not math.isfinite(now):
            return {}
        out = {}
        for counter, times in list(self._times.items()):
            kept = [t for t in times if 0.0 <= now - t <= self.window]
            if kept:
                self._times[counter] = deque(kept, maxlen=self._keep)
                out[counter] = len(kept)
            else:
                del self._times[counter]
        return out

    def summary(self, now: float, level: int, message: str) -> Summary:
        """The node's own ``(level, message)`` raised to WARN by any recent problem."""
        recent = self.recent(now)
        if recent and level < WARN:
            names = ', '.join(f'{k} x{n}' for k, n in sorted(recent.items()))
            level, message = WARN, f'problems in the last {self.window:g} s: {names}'
        return Summary(level, message, recent)
