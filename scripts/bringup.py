#!/usr/bin/env python3
"""Run the closed loop in simulation: the four installed nodes as separate processes.

The same executables `ros2 run` / `ros2 launch wmr_sim sim_approach.launch.py` start, found
through the ament index. Prints one line per window and the outcome; writes run.json,
run.png and the nodes' logs to --out. Run it in a shell that sourced scripts/env.sh
(scripts/demo.sh does that for you).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import random
import sys
import time


def _value(text: str) -> object:
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {'true': True, 'false': False}.get(text.lower(), text)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    from rfid_core.units import paper_xy_to_base
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    where = ap.add_mutually_exclusive_group()
    where.add_argument('--target', nargs=2, type=float, metavar=('X', 'Y'),
                       help='tag position in the world frame (m, REP 103); the robot starts '
                            'at the origin facing +x')
    where.add_argument('--paper-target', nargs=2, type=float, metavar=('X_CM', 'Y_CM'),
                       help="tag in the paper's frame (cm; x right, y forward); "
                            "default 150 120, the paper's first case")
    ap.add_argument('--alpha', type=float, default=0.5, help='first-window share (paper mode)')
    ap.add_argument('--mode', default='paper', choices=('paper', 'free', 'robust'))
    ap.add_argument('--method', default='fused', choices=('grid', 'ml', 'fused'))
    ap.add_argument('--rtf', type=float, default=20.0, help='real-time factor of the sim')
    ap.add_argument('--timeout', type=float, default=600.0, help='sim seconds before giving up')
    ap.add_argument('--out', type=Path, default=Path('out/demo'), help='output directory')
    ap.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='extra parameter, e.g. rfid_reader.sensor.p_miss=0.05 (repeatable)')
    args = ap.parse_args(argv)
    if args.target is None:
        args.target = paper_xy_to_base(*(args.paper_target or (150.0, 120.0)))
    overrides: dict[str, dict[str, object]] = {}
    for item in args.set:
        key, sep, value = item.partition('=')
        node, dot, param = key.partition('.')
        if not (sep and dot and param):
            ap.error(f'--set wants NODE.PARAM=VALUE, got {item!r}')
        overrides.setdefault(node, {})[param] = _value(value)
    args.overrides = overrides
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random(os.getpid()).randint(1, 100)))
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from wmr_sim.approach_monitor import ApproachMonitor
    from wmr_sim.bringup import System
    from wmr_sim.system import sim_system

    tx, ty = args.target
    specs = sim_system(tx, ty, args.alpha, args.mode, args.method, args.rtf, args.overrides)
    eps = float(args.overrides.get('rfid_planner', {}).get('eps', 0.30))
    print(f'Approach in simulation: tag at ({tx:.2f}, {ty:.2f}) m, mode {args.mode}, '
          f'alpha {args.alpha}, localizer {args.method}, real-time factor {args.rtf:g} '
          f'(ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]})', flush=True)
    rclpy.init()
    monitor = ApproachMonitor(parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('target_x', value=tx),
        Parameter('target_y', value=ty), Parameter('eps', value=eps),
        Parameter('timeout', value=args.timeout), Parameter('output_dir', value=str(args.out))])
    executor = SingleThreadedExecutor()
    executor.add_node(monitor)
    wall_limit = time.monotonic() + args.timeout / args.rtf + 60.0
    with System(specs, log_dir=args.out / 'logs') as system:
        # The base first, then the rest once the monitor sees it: no window goes unrecorded.
        system.start('wmr_sim')
        ready_by = time.monotonic() + 30.0
        while not monitor.connected and time.monotonic() < ready_by:
            executor.spin_once(timeout_sec=0.1)
        for spec in specs[1:]:
            system.start(spec.name)
        while not monitor.done and time.monotonic() < wall_limit:
            executor.spin_once(timeout_sec=0.1)
            dead = [n for n, up in system.alive().items() if not up]
            if dead:
                print(f'node(s) exited early: {", ".join(dead)}; see {args.out / "logs"}',
                      file=sys.stderr)
                break
    if not monitor.done:
        monitor._finish('timeout', 'no outcome within the wall-clock limit')
    success = monitor.record.success
    monitor.destroy_node()
    rclpy.try_shutdown()
    print(f'Wrote {args.out / "run.png"} and {args.out / "run.json"}')
    return 0 if success else 1


if __name__ == '__main__':
    sys.exit(main())
