"""Starting the simulated system's processes in an order in which nothing is missed."""

from __future__ import annotations

from rfid_bringup.system import START_ORDER
from rfid_ros.testing import spin_until


def start_after_base(system, executor, watcher, timeout: float = 30.0,
                     namespace: str | None = None) -> None:
    """Start the planner, the localizer and the reader (processes of ``system``), each once
    ``watcher`` (a node spun by ``executor``) sees the previous one's output topic: in the
    watcher's namespace, or in ``namespace`` (``/robot1``) when given."""
    for name, topic in START_ORDER:
        system.start(name)
        full = topic if namespace is None else f'{namespace}/{topic}'
        assert spin_until(executor, lambda t=full: watcher.count_publishers(t) >= 1, timeout), \
            f'{name} never published {full}'
