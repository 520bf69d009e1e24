"""The entry point every node's `main` shares: start, spin, stop cleanly, refuse bad config."""

from __future__ import annotations

from collections.abc import Callable
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from rfid_core.ros.params import ParameterError

EXIT_BAD_CONFIG = 2


def run_node(factory: Callable[[], Node], name: str, args: list[str] | None = None) -> int:
    """Create the node, spin it until shutdown; exit 2 with a clear message on bad parameters.

    ``on_shutdown`` of the node, when it has one, runs before the context goes down, so a
    planner can still say STOP.
    """
    rclpy.init(args=args)
    try:
        node = factory()
    except (ParameterError, ValueError) as err:
        print(f'{name}: invalid parameters: {err}', file=sys.stderr)
        rclpy.try_shutdown()
        return EXIT_BAD_CONFIG
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        hook = getattr(node, 'on_shutdown', None)
        if hook is not None and rclpy.ok():
            hook()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
