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


def wait_while_spinning(executor, condition: Callable[[], bool], timeout: float) -> bool:
    """Spin ``executor`` in a thread (as `rclpy.spin` would) until ``condition()`` holds or
    ``timeout`` wall seconds pass; the executor keeps spinning until it is shut down."""
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    executor.test_spin_thread = thread
    return wait_until(condition, timeout)


def stop_spinning(executor, timeout: float = 10.0) -> None:
    """Shut ``executor`` down and wait for the thread :func:`wait_while_spinning` started, so
    that no spin is still using the nodes when they are destroyed."""
    executor.shutdown(timeout_sec=timeout)
    thread = getattr(executor, 'test_spin_thread', None)
    if thread is not None:
        thread.join(timeout)
