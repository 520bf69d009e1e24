"""The reader core with its reads on a worker thread, so that a blocking read (a serial
exchange takes up to ``serial.timeout`` per request) never holds up the node's other
callbacks: odometry, commands, /diagnostics and the lifecycle services run while it waits.

:class:`~rfid_reader_driver.reader_core.ReaderCore` decides one event at a time and reads
through its backend inside ``tick``. :class:`CoreWorker` runs each ``tick`` on one worker
thread; an event that arrives while a tick is in progress (odometry, a command, a new target)
is queued and given to the core right after that tick, in the order it arrived, so the core
still sees one event at a time, in the order the node received them, as on a single-threaded
executor. The actions of the worker's work come back through :meth:`CoreWorker.take`;
``notify`` (in the node, a guard condition's trigger) says when there are some. An event that
finds the core free runs at once, on the caller's thread, and returns its actions.

Queries that decide nothing (``status``, ``extra``, ``backend``, ``target``...) go straight
to the core at any time: a report taken during a read describes the state before it. So does
each odometry sample's speed (``ReaderCore.heard_odom``), besides the queued sample: a read
during which the base moved fails when it returns, even the last of its scan. ROS-free.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
import functools
import threading
from typing import Any

from rfid_reader_driver.arbitration import Command
from rfid_reader_driver.reader_core import Action, Problem, ReaderCore, Settings

# The longest a transition that needs the core (deactivate, cleanup) waits for a read in
# progress: far above any read's own bound (timeout x retries x attempts of the backend).
DEFAULT_WAIT = 30.0
# Methods of the core that decide nothing: they run on the caller's thread at any time.
QUERIES = frozenset({'status', 'extra', 'antenna_pose', 'heard_odom'})


class CoreWorker:
    """``core`` behind one worker thread for its ticks; ``notify()`` is called (from the
    worker) whenever :meth:`take` has actions."""

    def __init__(self, core: ReaderCore, notify: Callable[[], None],
                 name: str = 'rfid-reader-io') -> None:
        self.core = core
        self._notify = notify
        self._mutex = threading.Lock()
        self._idle = threading.Condition(self._mutex)
        self._busy = False            # the core is in use, by the worker or by a caller
        self._tick_at: float | None = None
        self._queue: deque[Callable[[], list[Action]]] = deque()
        self._ready: list[Action] = []
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    # --- what the node calls instead of the core's own methods ---

    def tick(self, now: float) -> list[Action]:
        """Start the core's tick at ``now`` on the worker unless one is in progress (then
        this period is skipped); returns the actions ready so far."""
        with self._mutex:
            out, self._ready = self._ready, []
            if not self._busy and not self._closed:
                self._busy = True
                self._tick_at = now
                self._idle.notify_all()
        return out

    def on_truth(self, pose) -> list[Action]:
        return self._call(lambda: self.core.on_truth(pose))

    def on_odom(self, yaw: float | None, speeds) -> list[Action]:
        # Told at once, on this thread: a read in progress is then known to be one made while
        # the base moved when it returns, before the queued sample reaches on_odom.
        self.core.heard_odom(speeds)
        return self._call(lambda: self.core.on_odom(yaw, speeds))

    def on_antenna(self, angle: object) -> list[Action]:
        return self._call(lambda: self.core.on_antenna(angle))

    def on_command(self, cmd: Command, now: float) -> list[Action]:
        return self._call(lambda: self.core.on_command(cmd, now))

    def configure(self, settings: Settings) -> None:
        """New settings (validated by the node's parameters), applied when the core is free;
        an error of a queued one is counted (``core_errors``). Returns nothing: the actions
        ready for :meth:`take` stay there, in their order."""
        def apply() -> list[Action]:
            self.core.configure(settings)
            return []
        self._call(apply, hand_ready=False)

    def set_target(self, epc: str, now: float) -> list[Action]:
        return self._call(lambda: self.core.set_target(epc, now))

    def stop(self, now: float, wait: float = DEFAULT_WAIT) -> list[Action]:
        """The core's ``stop`` once the read in progress (if any) has ended: the node
        deactivates only after it."""
        return self.run_when_free(lambda: self.core.stop(now), wait)

    def take(self) -> list[Action]:
        """The actions of the worker's work since the last call, in order."""
        with self._mutex:
            out, self._ready = self._ready, []
        return out

    def close(self, wait: float = DEFAULT_WAIT) -> None:
        """End the worker after the read in progress; later ticks do nothing."""
        with self._mutex:
            self._closed = True
            self._idle.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(wait)

    @property
    def busy(self) -> bool:
        """True while the core is in use (a tick or a queued event in progress)."""
        with self._mutex:
            return self._busy

    def __getattr__(self, name: str) -> Any:
        # The core's state and queries (backend, scanner, target, in_scan, status, extra...)
        # as they are; any other method of the core is an event (it returns actions): it is
        # serialised like the ones above, so a method added to the core never races a read.
        value = getattr(self.core, name)
        if callable(value) and not name.startswith('_') and name not in QUERIES:
            return lambda *args, **kwargs: self._call(lambda: value(*args, **kwargs))
        return value

    # --- internals ---

    def run_when_free(self, fn: Callable[[], list[Action]],
                      wait: float = DEFAULT_WAIT) -> list[Action]:
        """Run ``fn`` on this thread once the core is free (queued work done first);
        TimeoutError after ``wait`` s."""
        with self._mutex:
            if not self._idle.wait_for(lambda: not self._busy, wait):
                raise TimeoutError(f'the reader stayed busy for {wait:g} s')
            ready = self._hold_locked()
        return self._run_held(ready, fn)

    def _call(self, fn: Callable[[], list[Action]], hand_ready: bool = True) -> list[Action]:
        with self._mutex:
            if self._busy:
                self._queue.append(fn)
                return []
            ready = self._hold_locked(hand_ready)
        return self._run_held(ready, fn)

    def _hold_locked(self, hand_ready: bool = True) -> list[Action]:
        """Take the core for this thread (the mutex held, the core free); with
        ``hand_ready``, the actions ready until now, which come before the caller's (else
        they stay for :meth:`take`)."""
        self._busy = True
        if not hand_ready:
            return []
        out, self._ready = self._ready, []
        return out

    def _run_held(self, ready: list[Action], fn: Callable[[], list[Action]]) -> list[Action]:
        try:
            return ready + list(fn())
        finally:
            self._release()

    def _release(self) -> None:
        with self._mutex:
            self._busy = False
            self._idle.notify_all()

    @staticmethod
    def _safely(fn: Callable[[], list[Action]]) -> list[Action]:
        try:
            return list(fn())
        except Exception as err:  # the worker must outlive any one event
            return [Problem('core_errors', f'reader core failed: {err!r}')]

    def _run(self) -> None:
        while True:
            with self._mutex:
                self._idle.wait_for(lambda: self._tick_at is not None or self._closed)
                if self._tick_at is None:  # closed
                    return
                now, self._tick_at = self._tick_at, None
            actions = self._safely(functools.partial(self.core.tick, now))
            while True:
                with self._mutex:
                    self._ready += actions
                    if not self._queue:
                        self._busy = False
                        self._idle.notify_all()
                        break
                    fn = self._queue.popleft()
                actions = self._safely(fn)
            self._notify()
