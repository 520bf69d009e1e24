"""Helpers for tests of nodes: a private rclpy Context, and bounded waits on a condition.

Package tests (run by `colcon test`) and the workspace's integration tests share them, so a
test waits for what it expects, for at most a bound, instead of sleeping.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import contextlib
import threading
import time

import rclpy
from rclpy.context import Context


@contextlib.contextmanager
def private_context() -> Iterator[Context]:
    """An initialised rclpy Context of its own, shut down on exit (as rclpy's tests do)."""
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def spin_until(executor, condition: Callable[[], bool], timeout: float) -> bool:
    """Spin ``executor`` until ``condition()`` holds or ``timeout`` wall seconds pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=0.05)
    return condition()


def wait_until(condition: Callable[[], bool], timeout: float, poll: float = 0.02) -> bool:
    """Wait (another thread spins) until ``condition()`` holds or ``timeout`` s pass."""
    event = threading.Event()
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() >= deadline:
            return condition()
        event.wait(poll)
    return True
