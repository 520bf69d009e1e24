"""The private rclpy Context of the node tests, as test/conftest.py gives the cross-package
tests: `colcon test` runs this directory on its own, where test/conftest.py is not seen."""

from __future__ import annotations

from collections.abc import Iterator
import os

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


@pytest.fixture
def context() -> Iterator[object]:
    from rfid_ros.testing import private_context
    with private_context() as ctx:
        yield ctx
