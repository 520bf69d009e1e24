"""Starting the simulated system's processes in an order in which nothing is missed."""

from __future__ import annotations

from rfid_bringup.system import START_ORDER
from rfid_ros.testing import spin_until


def start_after_base(system, executor, watcher, timeout: float = 30.0) -> None:
    """Start the planner, the localizer and the reader (processes of ``system``), each once
    ``watcher`` (a node spun by ``executor``) sees the previous one's output topic."""
    for name, topic in START_ORDER:
        system.start(name)
        assert spin_until(executor, lambda t=topic: watcher.count_publishers(t) >= 1, timeout), \
            f'{name} never published {topic}'
