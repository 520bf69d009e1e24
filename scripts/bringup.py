#!/usr/bin/env python3
"""Run the closed loop in simulation: the four installed nodes as separate processes.

The same executables `ros2 run` / `ros2 launch rfid_bringup sim_approach.launch.py` start, found
through the ament index. Prints one line per window and the outcome; writes run.json,
run.png and the nodes' logs to --out. With --record, bag_recorder records every topic to
<out>/bag (MCAP), run.png is drawn from that bag, and a paragraph sums the run up. Run it in
a shell that sourced scripts/env.sh (scripts/demo.sh does that for you).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import random
import shutil
import signal
import sys
import time

# Topics the recorder must have subscribed to before the nodes that publish first start
# (relative: in the robot's namespace; /clock is the robot's clock, see clock_remapping).
BASE_TOPICS = ('/clock', 'odom', 'ground_truth/pose', 'cmd_motion', 'cmd_vel', 'rfid/estimate')
LOOP_TOPICS = ('rfid/reads', 'rfid/plan')


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    from rfid_core.units import paper_xy_to_base
    from rfid_localizer.estimators import DEFAULT_METHOD, METHODS
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    where = ap.add_mutually_exclusive_group()
    where.add_argument('--target', nargs=2, type=float, metavar=('X', 'Y'),
                       help='tag position in the world frame (m, REP 103); the robot starts '
                            'at the origin facing +x')
    where.add_argument('--paper-target', nargs=2, type=float, metavar=('X_CM', 'Y_CM'),
                       help="tag in the paper's frame (cm; x right, y forward); "
                            "default 150 120, the paper's first case")
    ap.add_argument('--alpha', type=float,
                    help="first-window share (paper mode); None: the planner's own")
    ap.add_argument('--mode', choices=('paper', 'free', 'robust', 'active'),
                    help="the planner's mode; None: the planner's own")
    ap.add_argument('--method', default=DEFAULT_METHOD, choices=METHODS)
    ap.add_argument('--reader', default='default', choices=('default', 'paper'),
                    help='reader preset of the simulated reader and the localizer '
                         '(rfid_core.readers)')
    # 10: at 20, on two cores, the executor's ticks came too late for a 1 m window to end
    # inside its 10 s (aborted at 0.959 of 0.966 m); at 10 every window is done.
    ap.add_argument('--rtf', type=float, default=10.0, help='real-time factor of the sim')
    ap.add_argument('--timeout', type=float, default=600.0, help='sim seconds before giving up')
    ap.add_argument('--out', type=Path, default=Path('out/demo'), help='output directory')
    ap.add_argument('--record', action='store_true',
                    help='record every topic to <out>/bag (MCAP, replaced if there) and '
                         'draw run.png from it')
    ap.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='extra parameter, e.g. rfid_reader.sensor.p_miss=0.05 (repeatable)')
    ap.add_argument('--namespace', default='', metavar='NS',
                    help='run every node in this namespace (e.g. robot1): topics, frame ids '
                         'and the simulated clock (<NS>/clock) follow it, so several robots '
                         'can share one ROS domain; default: the root namespace')
    args = ap.parse_args(argv)
    from rfid_core.names import normalize_namespace
    try:
        args.namespace = normalize_namespace(args.namespace)
    except ValueError as err:
        ap.error(str(err))
    if args.target is None:
        args.target = paper_xy_to_base(*(args.paper_target or (150.0, 120.0)))
    from rfid_bringup.system import check_overrides, parse_overrides, sim_system
    try:
        args.overrides = parse_overrides(args.set)
        check_overrides(args.overrides, sim_system(record='bag' if args.record else None))
    except ValueError as err:
        ap.error(str(err))
    return args


# The shell's status of a run ended by Ctrl-C / SIGTERM (128 + SIGINT).
EXIT_INTERRUPTED = 130


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except KeyboardInterrupt:
        # Ctrl-C before the handlers are in place (while importing): nothing runs yet.
        print('bringup: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv: list[str] | None) -> int:
    args = parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random(os.getpid()).randint(1, 100)))
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Bool

    from rfid_bringup.approach_monitor import ApproachMonitor
    from rfid_bringup.bringup import already_running, DISCOVERY_WAIT, System
    from rfid_bringup.system import clock_remapping, planner_value, sim_system

    tx, ty = args.target
    bag = args.out / 'bag'
    if args.record and bag.exists():
        shutil.rmtree(bag)
    args.out.mkdir(parents=True, exist_ok=True)
    specs = sim_system(tx, ty, args.alpha, args.mode, args.method, args.rtf, args.overrides,
                       record=str(bag.resolve()) if args.record else None, reader=args.reader,
                       namespace=args.namespace)
    eps = float(planner_value(specs, 'eps'))
    mode, alpha = planner_value(specs, 'mode'), planner_value(specs, 'alpha')
    print(f'Approach in simulation: tag at ({tx:.2f}, {ty:.2f}) m, mode {mode}, '
          f'alpha {alpha}, localizer {args.method}, reader {args.reader}, '
          f'real-time factor {args.rtf:g} (ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}'
          f'{", namespace " + args.namespace if args.namespace else ""})', flush=True)
    # The signals only set a flag (rclpy's handlers would shut the context down under the
    # spin, a traceback): the loops below end and the nodes are stopped in order.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []
    signal.signal(signal.SIGINT, lambda n, _f: stop.append(n))
    signal.signal(signal.SIGTERM, lambda n, _f: stop.append(n))
    # The monitor watches this robot: in its namespace, on its clock.
    remaps = [a for old, new in clock_remapping(args.namespace) for a in ('-r', f'{old}:={new}')]
    monitor = ApproachMonitor(namespace=args.namespace or None,
                              cli_args=['--ros-args', *remaps] if remaps else None,
                              parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('target_x', value=tx),
        Parameter('target_y', value=ty), Parameter('eps', value=eps),
        Parameter('timeout', value=args.timeout), Parameter('output_dir', value=str(args.out))])
    executor = SingleThreadedExecutor()
    executor.add_node(monitor)

    def spin_until(condition, seconds: float) -> bool:
        # Ends early when a node exits: its reason is reported at once, not after a timeout.
        deadline = time.monotonic() + seconds
        while not condition() and time.monotonic() < deadline and not system.exited() \
                and not stop:
            executor.spin_once(timeout_sec=0.05)
        return condition()

    def recording(topics) -> bool:
        # Relative names resolve in the monitor's namespace; /clock is named as remapped.
        clock = dict(clock_remapping(args.namespace)).get('/clock', '/clock')
        return all(any(i.node_name == 'bag_recorder' for i in
                       monitor.get_subscriptions_info_by_topic(clock if t == '/clock' else t))
                   for t in topics)

    ready: list[bool] = []
    monitor.create_subscription(Bool, '/bag_recorder/ready', lambda m: ready.append(m.data),
                                QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))

    def not_recording(system, what: str, topics) -> int:
        dead = system.exited()
        for name, why in dead.items():
            print(f'bringup: {name} {why}', file=sys.stderr)
        if not dead:
            print(f'bringup: bag_recorder is not recording {what} ({", ".join(topics)}) '
                  f'after 60 s; see {args.out / "logs"}', file=sys.stderr)
        system.stop()
        monitor.destroy_node()
        rclpy.try_shutdown()
        return 2 if any(e.code == 2 for e in dead.values()) else 1

    # Another robot in this namespace (``robot1/`` and ``robot1`` are one namespace) would
    # drive on this one's estimate: give discovery a moment, then refuse to start beside it.
    deadline = time.monotonic() + DISCOVERY_WAIT
    while time.monotonic() < deadline and not stop:
        executor.spin_once(timeout_sec=0.05)
    taken = already_running(specs, monitor.get_node_names_and_namespaces())
    if taken or stop:
        if taken:
            print(f'bringup: {", ".join(taken)} already running on this ROS domain: another '
                  'robot has this namespace; give this one another --namespace',
                  file=sys.stderr)
        monitor.destroy_node()
        rclpy.try_shutdown()
        return 2 if taken else EXIT_INTERRUPTED
    wall_limit = time.monotonic() + args.timeout / args.rtf + 60.0
    codes: dict[str, int] = {}
    with System(specs, log_dir=args.out / 'logs') as system:
        # The base first (after the recorder), then the rest once the monitor sees it: no
        # window goes unrecorded. The reader starts last: its reads begin the loop.
        if args.record:
            system.start('bag_recorder')
        system.start('wmr_sim')
        spin_until(lambda: monitor.connected, 30.0)
        if args.record and not spin_until(lambda: recording(BASE_TOPICS), 60.0) and not stop:
            return not_recording(system, 'the base', BASE_TOPICS)
        if not system.exited() and not stop:
            system.start('motion_executor')
            system.start('rfid_localizer')
            system.start('rfid_planner')
        # The reader begins the loop: it starts only once the recorder records every topic
        # whose publisher runs (its ~/ready) and has subscribed to the reads.
        if args.record and not spin_until(lambda: ready and recording(LOOP_TOPICS), 60.0) \
                and not stop:
            return not_recording(system, 'the loop', LOOP_TOPICS)
        if not system.exited() and not stop:
            system.start('rfid_reader')
        while not monitor.done and time.monotonic() < wall_limit and not system.exited() \
                and not stop:
            executor.spin_once(timeout_sec=0.1)
        dead = system.exited()
        codes = system.stop(last=('bag_recorder',))
    if stop and not monitor.done:
        print(f'bringup: interrupted; the nodes stopped (exit codes {codes}); their logs are '
              f'in {args.out / "logs"}', file=sys.stderr)
        monitor.destroy_node()
        rclpy.try_shutdown()
        return EXIT_INTERRUPTED
    if dead and not monitor.done:
        # A node that refused to start (or died): say which and why; no run to report.
        for name, why in dead.items():
            print(f'bringup: {name} {why}', file=sys.stderr)
        print(f'bringup: stopped; the nodes\' logs are in {args.out / "logs"}', file=sys.stderr)
        monitor.destroy_node()
        rclpy.try_shutdown()
        return 2 if any(e.code == 2 for e in dead.values()) else 1
    if not monitor.done:
        monitor._finish('timeout', 'no outcome within the wall-clock limit')
    success = monitor.record.success
    monitor.destroy_node()
    rclpy.try_shutdown()
    print(f'Wrote {args.out / "run.png"} and {args.out / "run.json"}')
    if args.record:
        plot_from_bag(bag, args.out / 'run.png', codes.get('bag_recorder'), args.namespace)
    return 0 if success else 1


def plot_from_bag(bag: Path, png: Path, code: int | None, namespace: str = '') -> None:
    """Draw the run (of the robot in ``namespace``) from its bag and sum it up in a
    paragraph."""
    from rfid_core.run_data import read_run
    from rfid_core.run_record import plot_run
    from rfid_eval.plot_tool import record_from_bag, run_summary

    if code != 0:
        print(f'bag_recorder ended with status {code}; the bag may be incomplete',
              file=sys.stderr)
    try:
        record = record_from_bag(read_run(bag, namespace))
    except Exception as err:  # no bag, an unreadable bag: the run itself is reported above
        print(f'cannot read the bag {bag}: {err}', file=sys.stderr)
        return
    plot_run(record, png)
    print()
    print(run_summary(record, png, bag))

if __name__ == '__main__':
    sys.exit(main())
