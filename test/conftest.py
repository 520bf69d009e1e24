"""Shared fixtures of the cross-package tests: a private rclpy Context per test."""

from __future__ import annotations

from collections.abc import Callable, Iterator
import os
import sys
import threading

import pytest

from rfid_ros.testing import private_context, spin_until, wait_until

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


@pytest.fixture
def context() -> Iterator[object]:
    with private_context() as ctx:
        yield ctx


@pytest.fixture
def fast_thread_switching() -> Iterator[None]:
    """A MultiThreadedExecutor hands every callback from its spinning thread to a worker;
    with CPython's default 5 ms GIL switch interval each hand-off can wait that long, which
    caps a whole in-process system at a few hundred callbacks per second (a simulation at
    20x real time needs thousands). A shorter interval restores the throughput."""
    before = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    try:
        yield
    finally:
        sys.setswitchinterval(before)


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


# Start order of the simulated system after the base: each node's listeners exist before the
# node that talks to them, so no window is commanded before the base and a watcher hear it.
START_ORDER = (('rfid_planner', '/cmd_motion'), ('rfid_localizer', '/rfid/estimate'),
               ('rfid_reader', '/rfid/reads'))


def start_after_base(system, executor, watcher, timeout: float = 30.0) -> None:
    """Start the planner, the localizer and the reader (processes of ``system``), each once
    ``watcher`` (a node spun by ``executor``) sees the previous one's output topic."""
    for name, topic in START_ORDER:
        system.start(name)
        assert spin_until(executor, lambda t=topic: watcher.count_publishers(t) >= 1, timeout), \
            f'{name} never published {topic}'
