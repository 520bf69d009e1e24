#!/usr/bin/env python3
"""Run the approach on a real robot: the serial reader, the localizer, the planner and the
motion executor as separate processes (the hardware profile of rfid_bringup.system).

Reads the robot file (a copy of rfid_bringup/config/robot.yaml), starts the nodes, and
prints what a person must watch: each node's health when it changes, each estimate, each
window the planner commands, and the outcome. Ctrl-C stops every node (the executor stops
the base). With the file's ``dry_run: true`` (the template's) or ``--dry-run`` the robot
never moves; with ``dry_run: turns`` or ``--dry-run-turns`` it turns in place to scan
(base pointing) and never drives. Exit 0 on arrival, 1 on another outcome or an early exit,
2 on a bad file (or a planner or executor of the same name already running), 130 on Ctrl-C /
SIGTERM.
Run it in a shell that sourced scripts/env.sh (or a ROS 2 Jazzy install with the workspace).
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import shlex
import signal
import sys
import time

TERMINAL = ('ARRIVED', 'NOT_FOUND', 'FAILED')
# The shell's status of a run ended by Ctrl-C (128 + SIGINT).
EXIT_INTERRUPTED = 130


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--config', type=Path, required=True, help='the robot file (YAML)')
    dry = ap.add_mutually_exclusive_group()
    dry.add_argument('--dry-run', dest='dry_run', action='store_true', default=None,
                     help='scan, locate and plan; command no motion (overrides the file)')
    dry.add_argument('--drive', dest='dry_run', action='store_false',
                     help="let the executor drive (overrides the file's dry_run)")
    dry.add_argument('--dry-run-turns', dest='dry_run', action='store_const', const='turns',
                     help='a dry run in which the reader turns the robot in place to scan '
                          "(pointing base); the planner's windows are never executed "
                          "(overrides the file's dry_run)")
    ap.add_argument('--out', type=Path, default=Path('out/robot'), help='folder of the logs')
    ap.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='extra parameter, e.g. rfid_reader.serial.port=/dev/ttyACM0')
    ap.add_argument('--print', dest='print_only', action='store_true',
                    help='print the command lines and exit')
    args = ap.parse_args(argv)
    from rfid_bringup.system import hardware_system, parse_overrides
    try:
        overrides = parse_overrides(args.set)
        args.specs = hardware_system(str(args.config), args.dry_run, overrides)
    except (OSError, ValueError) as err:
        ap.error(str(err))
    return args


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except KeyboardInterrupt:
        # Ctrl-C before the handlers below are in place (while importing, starting): the
        # System's context manager has stopped whatever had started.
        print('robot_bringup: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv: list[str] | None) -> int:
    args = parse_args(argv)
    from ament_index_python.packages import PackageNotFoundError

    from rfid_bringup.bringup import node_command
    from rfid_bringup.system import PLANNED_MOTION

    commands = []
    for spec in args.specs:
        try:
            commands.append(node_command(spec, args.out / 'logs' / 'params'))
        except PackageNotFoundError:
            print(f'robot_bringup: package {spec.package} (for {spec.executable}) is not '
                  'installed: build the workspace with it, then source it again',
                  file=sys.stderr)
            return 2
        except (FileNotFoundError, OSError) as err:
            print(f'robot_bringup: {err}', file=sys.stderr)
            return 2
    if args.print_only:
        for command in commands:
            print(shlex.join(command))
        return 0
    dry = next(s for s in args.specs if s.name == 'motion_executor').parameters.get('dry_run')
    # A dry run with turns: the planner's windows go to a topic nothing executes.
    plans = dict(next(s for s in args.specs if s.name == 'rfid_planner').remappings).get(
        'cmd_motion', 'cmd_motion')
    turns = plans == PLANNED_MOTION
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from rfid_bringup.bringup import already_running, DISCOVERY_WAIT

    stop: list[int] = []
    # rclpy's own handlers would shut the context down under the spin (a traceback): the
    # signals only set a flag, and the loop below stops the nodes.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, lambda n, _f: stop.append(n))
    signal.signal(signal.SIGTERM, lambda n, _f: stop.append(n))
    watcher = Node('robot_watch')
    executor = SingleThreadedExecutor()
    executor.add_node(watcher)

    def spin_for(seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not stop:
            executor.spin_once(timeout_sec=0.05)

    try:
        # Another robot's planner or executor under the same names would command this base
        # too: give discovery a moment, then refuse to start beside one.
        spin_for(DISCOVERY_WAIT)
        taken = already_running(args.specs, watcher.get_node_names_and_namespaces())
        if taken:
            print(f'robot_bringup: {", ".join(taken)} already running on this ROS domain: '
                  'stop it first (or run this robot on another ROS_DOMAIN_ID)', file=sys.stderr)
            return 2
        if stop:
            return EXIT_INTERRUPTED
        mode = ('DRY RUN: nothing moves' if dry else
                'DRY RUN: the robot turns in place to scan, never drives' if turns else
                'DRIVING')
        print(f'Approach on the robot ({mode}), logs in {args.out}/logs', flush=True)
        return _watch(args, watcher, executor, stop, bool(dry), turns, plans, spin_for)
    except ExternalShutdownException:
        return EXIT_INTERRUPTED
    finally:
        executor.shutdown()
        watcher.destroy_node()
        rclpy.try_shutdown()


def _watch(args: argparse.Namespace, watcher, executor, stop: list[int], dry: bool,
           turns: bool, plans: str, spin_for) -> int:
    """Start the nodes, print what happens until an outcome, an exit or a signal; stop."""
    from diagnostic_msgs.msg import DiagnosticArray

    from rfid_bringup.approach_monitor import command_sample
    from rfid_bringup.bringup import System
    from rfid_bringup.system import HARDWARE_START_ORDER
    from rfid_core.run_monitor import is_reader_turn
    from rfid_interfaces.msg import MotionCommand, TargetEstimate

    outcomes = {getattr(MotionCommand, f'OUTCOME_{n}'): n for n in
                ('NONE', 'ARRIVED', 'NOT_FOUND', 'FAILED', 'HOLD', 'CANCELED', 'SHUTDOWN')}
    levels = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
    dry = dry or turns
    seen: dict[str, tuple[int, str]] = {}
    ended: list[str] = []

    def on_diagnostics(msg) -> None:
        for s in msg.status:
            level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
            key = (level, s.message if level else '')
            if seen.get(s.name) != key:
                seen[s.name] = key
                print(f'[health] {s.name}: {levels.get(level, level)} {s.message}', flush=True)

    def on_estimate(msg) -> None:
        if msg.found:
            print(f'[scan {msg.scan_id}] tag at {msg.range:.2f} m, bearing '
                  f'{math.degrees(msg.bearing):+.0f} deg', flush=True)
        else:
            print(f'[scan {msg.scan_id}] tag not heard', flush=True)

    def on_command(msg) -> None:
        if is_reader_turn(command_sample(msg)):
            return  # the reader's own scan turns
        outcome = outcomes.get(msg.outcome, str(msg.outcome))
        if msg.mode == MotionCommand.MOVE:
            print(f'[plan] turn {math.degrees(msg.heading):+.0f} deg, drive {msg.distance:.2f} m'
                  f' in {msg.duration:.1f} s{" (not executed: dry run)" if dry else ""}',
                  flush=True)
        else:
            print(f'[plan] STOP {outcome}: {msg.reason}', flush=True)
            if outcome in TERMINAL:
                ended.append(outcome)

    watcher.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 50)
    watcher.create_subscription(TargetEstimate, 'rfid/estimate', on_estimate, 10)
    watcher.create_subscription(MotionCommand, plans, on_command, 10)
    code = 1
    dead = {}
    with System(args.specs, log_dir=args.out / 'logs', env=os.environ) as system:
        for name in HARDWARE_START_ORDER:
            if stop:
                break
            system.start(name)
            spin_for(1.0)
        while not stop and not ended and not dead:
            executor.spin_once(timeout_sec=0.1)
            dead = system.exited()
        for name, why in dead.items() if not stop else ():
            print(f'robot_bringup: {name} {why}; its log: {system.log(name)}', file=sys.stderr)
        codes = system.stop()
        if ended:
            code = 0 if ended[0] == 'ARRIVED' else 1
        elif stop:
            code = EXIT_INTERRUPTED
    print(f'outcome: {ended[0] if ended else "interrupted" if stop else "stopped"}; '
          f'exit codes {codes}')
    return code


if __name__ == '__main__':
    sys.exit(main())
