"""Helpers for tests of nodes: a private rclpy Context, bounded waits on a condition, and an
action client that can be used from a thread other than the one spinning it.

Package tests (run by `colcon test`) and the workspace's integration tests share them, so a
test waits for what it expects, for at most a bound, instead of sleeping.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
import contextlib
import threading
import time

import rclpy
from rclpy.action import ActionClient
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
    ``timeout`` wall seconds pass; the executor keeps spinning until :func:`stop_spinning`."""
    stop = threading.Event()

    def spin() -> None:
        # A loop of bounded spins, not Executor.spin(): rclpy's shutdown() destroys the
        # executor's guard condition without waiting for a spin in progress, which then
        # fails in its thread. Here the thread ends first and shutdown() comes after.
        while not stop.is_set() and executor.context.ok():
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception:
                if stop.is_set() or not executor.context.ok():
                    return
                raise

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    executor.test_spin_thread = thread
    executor.test_spin_stop = stop
    return wait_until(condition, timeout)


def stop_spinning(executor, timeout: float = 10.0) -> None:
    """End the thread :func:`wait_while_spinning` started and then shut ``executor`` down, so
    that no spin is still using the nodes when they are destroyed."""
    stop = getattr(executor, 'test_spin_stop', None)
    thread = getattr(executor, 'test_spin_thread', None)
    if stop is not None:
        stop.set()
    if thread is not None:
        thread.join(timeout)
    executor.shutdown(timeout_sec=timeout)


class ThreadSafeActionClient(ActionClient):
    """An ActionClient whose requests may be sent from any thread while another spins it.

    rclpy's async requests (goal, cancel, result) send the request and then register its
    future (ros2/rclpy#1123): spun by another thread, the client can take the response in
    between, log "Ignoring unexpected ... response" and leave the future pending for ever.
    Here sending and registering are one step, which handling a response waits for.
    """

    def __init__(self, *args, **kwargs) -> None:
        self._registering = threading.RLock()
        super().__init__(*args, **kwargs)

    def send_goal_async(self, *args, **kwargs):
        with self._registering:
            return super().send_goal_async(*args, **kwargs)

    def _cancel_goal_async(self, goal_handle):
        with self._registering:
            return super()._cancel_goal_async(goal_handle)

    def _get_result_async(self, goal_handle):
        with self._registering:
            return super()._get_result_async(goal_handle)

    async def execute(self, taken_data):
        with self._registering:
            pass  # a request being sent is registered before its response is looked up
        await super().execute(taken_data)
