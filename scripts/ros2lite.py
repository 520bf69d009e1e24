#!/usr/bin/env python3
"""The few `ros2` commands the robot steps use, for the PyPI wheels (no ros2cli there):

  scripts/ros2lite.py run PACKAGE EXECUTABLE [ARGS...]       like `ros2 run`
  scripts/ros2lite.py topic echo [--once] [--timeout S] TOPIC like `ros2 topic echo`
  scripts/ros2lite.py lifecycle get NODE                      like `ros2 lifecycle get`
  scripts/ros2lite.py lifecycle set NODE TRANSITION           like `ros2 lifecycle set`

Same arguments as `ros2`, so a step reads the same with either. Run it in a shell that sourced
scripts/env.sh. `topic echo` takes the topic's type from the graph and subscribes best effort
(it hears reliable and best-effort publishers alike); messages print as YAML-like text.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import importlib
import math
import os
import sys

# ros2 lifecycle's transition labels (lifecycle_msgs/msg/Transition).
TRANSITIONS = {'configure': 1, 'cleanup': 2, 'activate': 3, 'deactivate': 4, 'shutdown': 5}
EXIT_FAILED, EXIT_TIMEOUT = 1, 3


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog='ros2lite.py', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='run an installed executable, as ros2 run does')
    run.add_argument('package')
    run.add_argument('executable')
    run.add_argument('args', nargs=argparse.REMAINDER)
    topic = sub.add_parser('topic').add_subparsers(dest='verb', required=True)
    echo = topic.add_parser('echo', help="print a topic's messages")
    echo.add_argument('--once', action='store_true', help='print one message, then exit')
    echo.add_argument('--timeout', type=float, default=math.inf,
                      help='give up (exit 3) after this many seconds without a message')
    echo.add_argument('topic')
    life = sub.add_parser('lifecycle').add_subparsers(dest='verb', required=True)
    get = life.add_parser('get', help="a managed node's state")
    get.add_argument('node')
    change = life.add_parser('set', help='ask a managed node for a transition')
    change.add_argument('node')
    change.add_argument('transition', choices=sorted(TRANSITIONS))
    args = ap.parse_args(argv)
    if args.command == 'topic' and not args.timeout > 0:
        ap.error('--timeout must be > 0')
    return args


def message_class(type_name: str) -> type:
    """The Python class of 'pkg/msg/Type' (as the graph names it); ValueError if malformed."""
    parts = type_name.split('/')
    if len(parts) != 3 or not all(parts) or parts[1] not in ('msg', 'srv', 'action'):
        raise ValueError(f'not a message type: {type_name!r}')
    return getattr(importlib.import_module(f'{parts[0]}.{parts[1]}'), parts[2])


def to_text(msg: object, indent: int = 0) -> str:
    """A message as ros2 topic echo prints it (YAML-like): one field a line, nested
    messages indented, sequences of numbers on one line."""
    pad = '  ' * indent
    fields = getattr(msg, 'get_fields_and_field_types', None)
    if fields is None:
        return f'{pad}{_scalar(msg)}'
    lines = []
    for name in fields():
        value = getattr(msg, name)
        if hasattr(value, 'get_fields_and_field_types'):
            lines.append(f'{pad}{name}:')
            lines.append(to_text(value, indent + 1))
        elif isinstance(value, (list, tuple)) or type(value).__name__ in ('ndarray', 'array'):
            items = list(value)
            if items and hasattr(items[0], 'get_fields_and_field_types'):
                lines.append(f'{pad}{name}:')
                for item in items:
                    body = to_text(item, indent + 2).lstrip()
                    lines.append(f'{pad}- {body}'.replace('\n', '\n  '))
            else:
                lines.append(f'{pad}{name}: [{", ".join(_scalar(v) for v in items)}]')
        else:
            lines.append(f'{pad}{name}: {_scalar(value)}')
    return '\n'.join(lines)


def _scalar(value: object) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if hasattr(value, 'item'):  # numpy scalars
        value = value.item()
    return str(value)


def _run(args: argparse.Namespace) -> int:
    from rfid_bringup.bringup import resolve_executable
    try:
        path = resolve_executable(args.package, args.executable)
    except (FileNotFoundError, LookupError) as err:
        print(f'ros2lite.py run: {err}', file=sys.stderr)
        return EXIT_FAILED
    os.execv(str(path), [str(path), *args.args])
    return EXIT_FAILED  # not reached


def _spin_until(executor, done, timeout: float) -> bool:
    import time
    end = time.monotonic() + timeout
    while not done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=min(0.1, max(0.0, end - time.monotonic())))
    return done()


def _echo(node, executor, args: argparse.Namespace) -> int:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    topic = node.resolve_topic_name(args.topic)
    types: list[str] = []

    def found() -> bool:
        types[:] = dict(node.get_topic_names_and_types()).get(topic, [])
        return bool(types)
    if not _spin_until(executor, found, min(args.timeout, 10.0)):
        print(f'no publisher of {topic} seen yet', file=sys.stderr)
        return EXIT_TIMEOUT
    got: list[object] = []

    def on_msg(msg: object) -> None:
        got.append(msg)
        print(to_text(msg) + '\n---', flush=True)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(message_class(types[0]), topic, on_msg, qos)
    seen = 0
    while True:
        if not _spin_until(executor, lambda n=seen: len(got) > n, args.timeout):
            print(f'no message on {topic} within {args.timeout:g} s', file=sys.stderr)
            return EXIT_TIMEOUT
        if args.once:
            return 0
        seen = len(got)


def _lifecycle(node, executor, args: argparse.Namespace) -> int:
    from lifecycle_msgs.srv import ChangeState, GetState
    name = node.resolve_service_name(args.node).rstrip('/')
    if args.verb == 'get':
        client, request = node.create_client(GetState, f'{name}/get_state'), GetState.Request()
    else:
        client, request = node.create_client(ChangeState, f'{name}/change_state'), \
            ChangeState.Request()
        request.transition.id = TRANSITIONS[args.transition]
    if not _spin_until(executor, client.service_is_ready, 10.0):
        print(f'{name} is not a managed node that answers (no {client.srv_name})',
              file=sys.stderr)
        return EXIT_TIMEOUT
    future = client.call_async(request)
    if not _spin_until(executor, future.done, 60.0):
        print(f'{name} did not answer within 60 s', file=sys.stderr)
        return EXIT_TIMEOUT
    response = future.result()
    if args.verb == 'get':
        print(f'{response.current_state.label} [{response.current_state.id}]')
        return 0
    print('Transitioning successful' if response.success else 'Transitioning failed')
    return 0 if response.success else EXIT_FAILED


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    if args.command == 'run':
        return _run(args)
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    rclpy.init()
    node = rclpy.create_node(f'ros2lite_{os.getpid()}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        return (_echo if args.command == 'topic' else _lifecycle)(node, executor, args)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
