"""The planner's watchdog (ROS-free): when to stop and hold an approach, resume it, give up.

An approach may only move the robot while its inputs are sound. Three kinds of fault put it
on hold (the planner commands STOP once, on the transition into the hold):

- ``writer``: the estimate's publisher lost its liveliness (the localizer died or hangs);
- ``stale``: no usable estimate for longer than ``estimate_timeout`` since the approach's
  last one (a window plus a scan is the longest normal gap), counted from the approach's
  start at the earliest: a planner started late never holds on a timeout it had no chance
  to meet. Before its first estimate an approach has commanded nothing, so a localizer that
  is slow to start is no fault;
- ``status:<name>``: a watched node (localizer, reader) reports ERROR on /diagnostics.

Each fault clears on its own evidence: a live writer again, a fresh estimate (which also
proves a live writer), the status leaving ERROR. Once none is left the approach resumes from
the next scan that started after the STOP. A hold that outlasts ``fault_budget`` ends the
approach. Faults describe the system, not one approach: they outlive an approach's end and
put the next one on hold from its start.

Times are seconds on one clock (the node's, simulated or not); the watchdog reads none.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from rfid_core.settings import setting, validate

NONE = 'none'
STOP = 'stop'
RESUME = 'resume'
ABORT = 'abort'

WRITER = 'writer'
STALE = 'stale'
STATUS = 'status:'


@dataclass(frozen=True)
class WatchdogConfig:
    """Limits of the watchdog (s); validated on construction (ValueError with the reason)."""

    estimate_timeout: float = setting(
        15.0, 'An approach with no usable estimate for this long (s) is stopped and held until '
        'estimates arrive again; longer than a window plus a scan.', 0.01, 3600.0)
    fault_budget: float = setting(
        60.0, 'An approach held by faults (estimates lost or stale, a watched node at ERROR) '
        'for longer than this (s) is aborted.', 0.01, 1e6)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class Action:
    """What the planner must do now: ``kind`` NONE, STOP, RESUME or ABORT, with the reason."""

    kind: str = NONE
    reason: str = ''


_NOTHING = Action()


class Watchdog:
    """Tracks the faults and the hold of the current approach."""

    def __init__(self, config: WatchdogConfig | None = None) -> None:
        self.config = config or WatchdogConfig()
        self.faults: dict[str, str] = {}
        self.active = False
        self._last_estimate: float | None = None
        self._started: float | None = None
        self._hold_since: float | None = None
        self._start_pending = False

    @property
    def holding(self) -> bool:
        """True while an active approach must not move the robot."""
        return self.active and bool(self.faults)

    @property
    def reason(self) -> str:
        """Every current fault, in a stable order."""
        return '; '.join(self.faults[k] for k in sorted(self.faults))

    def start(self, now: float | None) -> Action:
        """An approach begins at ``now``; STOP if a fault already stands.

        ``now`` None: the clock is not set yet (simulated time before the first /clock); a
        standing fault then stops at the first tick. The estimate timer starts at the
        approach's first estimate.
        """
        self.active = True
        self._last_estimate = None
        self._started = now
        self.faults.pop(STALE, None)
        self._hold_since = None
        self._start_pending = now is None
        if now is None:
            return _NOTHING
        return self._update(now, was_holding=False)

    def end(self) -> None:
        """The approach is over (arrived, failed, cancelled, aborted)."""
        self.active = False
        self._hold_since = None

    def estimate(self, now: float) -> Action:
        """A usable estimate arrived: the localizer is alive and current."""
        before = self.holding
        self._last_estimate = now
        self.faults.pop(STALE, None)
        self.faults.pop(WRITER, None)
        return self._update(now, before)

    def writer(self, alive: bool, now: float | None) -> Action:
        """The estimate publisher's liveliness: ``alive`` False when the last one was lost."""
        before = self.holding
        if alive:
            self.faults.pop(WRITER, None)
        else:
            self.faults[WRITER] = 'estimate publisher lost'
        return self._update(now, before)

    def status(self, name: str, error: bool, now: float | None) -> Action:
        """A watched node's /diagnostics status: ``error`` True at ERROR level."""
        before = self.holding
        key = STATUS + name
        if error:
            self.faults[key] = f'{name} reports ERROR'
        else:
            self.faults.pop(key, None)
        return self._update(now, before)

    def tick(self, now: float) -> Action:
        """The periodic check: estimate timeout, then the fault budget."""
        if not self.active:
            return _NOTHING
        if self._start_pending:
            self._start_pending = False
            self._started = now
            return self._update(now, was_holding=False)
        before = self.holding
        since = self._last_estimate
        if since is not None and self._started is not None:
            since = max(since, self._started)
        gap = math.nan if since is None else now - since
        if gap > self.config.estimate_timeout:
            self.faults[STALE] = (f'no estimate for {gap:.1f} s (estimate_timeout '
                                  f'{self.config.estimate_timeout:g} s)')
        action = self._update(now, before)
        if action.kind != NONE:
            return action
        if self.holding and self._hold_since is None:
            # The hold began while the clock was not set: time it from here.
            self._hold_since = now
        if self._hold_since is not None and now - self._hold_since > self.config.fault_budget:
            reason = (f'approach failed: held {now - self._hold_since:.1f} s > fault_budget '
                      f'{self.config.fault_budget:g} s ({self.reason})')
            self.end()
            return Action(ABORT, reason)
        return _NOTHING

    def _update(self, now: float | None, was_holding: bool) -> Action:
        if self.holding and not was_holding:
            self._hold_since = now
            return Action(STOP, 'hold: ' + self.reason)
        if was_holding and not self.holding:
            held = (now - self._hold_since if now is not None and self._hold_since is not None
                    else 0.0)
            self._hold_since = None
            return Action(RESUME, f'inputs sound again after {held:.1f} s')
        return _NOTHING
