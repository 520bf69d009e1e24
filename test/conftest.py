"""Shared fixtures of the cross-package tests: a private rclpy Context per test."""

from __future__ import annotations

from collections.abc import Iterator
import os
import sys

import pytest

from rfid_ros.testing import private_context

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
