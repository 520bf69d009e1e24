"""The entry point every node's `main` shares: start, spin, stop cleanly, refuse bad config."""

from __future__ import annotations

from collections.abc import Callable
import signal
import sys
import time

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from rfid_ros.params import ParameterError

EXIT_BAD_CONFIG = 2

# Parameters rclpy itself declares on every node.
_BUILTIN_PARAMETERS = frozenset({'use_sim_time', 'start_type_description_service'})


def unknown_parameters(node: Node) -> list[str]:
    """Names given to ``node`` (by -p or a params file) that it does not declare.

    rclpy silently drops overrides of undeclared parameters, so a misspelt name would run the
    node with the default; the entry point refuses them instead.
    """
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    declared = set(node._parameters) | _BUILTIN_PARAMETERS
    return sorted(name for name in overrides if name not in declared)


def _rcl_reason(err: Exception) -> str:
    """The first sentence of an rcl error: what was wrong, without the C source locations."""
    text = str(err).removeprefix('failed to initialize rcl: ')
    return text.split(', at /')[0]


DRAIN_LIMIT = 2.0  # s of wall clock a node may take to handle what already reached it
DRAIN_QUIET = 0.05  # s: a spin that waited this long for work found none


def _drain(executor: SingleThreadedExecutor, progress: Callable[[], int] | None) -> None:
    """Spin until a spin waits DRAIN_QUIET for work and ``progress`` did not move (a spin
    that ran a timer returns at once: messages may still wait), at most DRAIN_LIMIT."""
    if progress is None:
        return
    end = time.monotonic() + DRAIN_LIMIT
    before = progress()
    while time.monotonic() < end:
        t0 = time.monotonic()
        executor.spin_once(timeout_sec=DRAIN_QUIET)
        after = progress()
        if after == before and time.monotonic() - t0 >= DRAIN_QUIET:
            return
        before = after


def run_node(factory: Callable[[], Node], name: str, args: list[str] | None = None) -> int:
    """Create the node, spin it until SIGINT/SIGTERM; exit 2 with a clear message on bad
    parameters.

    The signals only set a flag: rclpy's own handler raises KeyboardInterrupt wherever the
    interpreter happens to be, including inside a message conversion, which then fails with
    an unrelated error. Here the loop ends between callbacks, and ``on_shutdown`` of the
    node, when it has one, still runs with the middleware up, so a planner can say STOP.

    A node with ``drain_progress`` (a callable returning a count of what it has handled) is
    spun on after the signal, before its hook, while each spin still handles something and
    for at most ``DRAIN_LIMIT`` seconds: a recorder then writes what had already reached it
    (messages waiting in its subscriptions' queues when the signal came).
    """
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as err:
        # A malformed command line (`-p name` without a value, a missing params file).
        print(f'{name}: invalid arguments: {_rcl_reason(err)}', file=sys.stderr)
        return EXIT_BAD_CONFIG
    stop = []

    def request_stop(signum, _frame) -> None:
        stop.append(signum)

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    try:
        node = factory()
    except (ParameterError, ValueError) as err:
        print(f'{name}: invalid parameters: {err}', file=sys.stderr)
        rclpy.try_shutdown()
        return EXIT_BAD_CONFIG
    unknown = unknown_parameters(node)
    if unknown:
        valid = ', '.join(sorted(set(node._parameters) - _BUILTIN_PARAMETERS))
        print(f'{name}: invalid parameters: unknown {", ".join(unknown)}; '
              f'valid names: {valid}', file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
        return EXIT_BAD_CONFIG
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    finally:
        if rclpy.ok():
            _drain(executor, getattr(node, 'drain_progress', None))
        hook = getattr(node, 'on_shutdown', None)
        if hook is not None and rclpy.ok():
            hook()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
