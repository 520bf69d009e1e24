#!/usr/bin/env python3
"""The process loop under CPU load: the evaluator's modules' windows, N of N runs.

Starts ``--busy`` CPU-bound processes (plain ``while True`` loops, ended by their PIDs when
the check is over), then runs the installed executables of the simulated system as separate
processes (:class:`rfid_bringup.bringup.System`, in ``START_ORDER``, each once the previous
one's output is seen) ``--runs`` times, each watched by an ApproachMonitor in this process,
and compares every run's windows (heading, distance) with what the evaluator's modules
command at the poses that run's robot stood at for its scans
(:meth:`rfid_eval.evaluate.Evaluator.replay`, as ``test/test_closed_loop.py`` does): every
window to 1e-6 and the same end. The headless run from the start
(:meth:`~rfid_eval.evaluate.Evaluator.run`) is printed beside, and its first window must be
the processes' too; its later ones start from where its own base ended each window, a few
mm from the processes' robot, and are not compared. Prints a table; exits 0 only if every
run agrees.

Run it in a shell that sourced scripts/env.sh; it talks to nothing off this machine
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and uses its own ROS_DOMAIN_ID unless one is set.
Every wait is bounded (``--timeout`` wall seconds per run).
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time

from rfid_core.cli import (
    finite_float,
    nonnegative_int,
    output_problem,
    positive_float,
    positive_int,
)

BUSY = 'while True:\n    pass\n'
TOLERANCE = 1e-6   # every window against the replay, the first against the headless run (rad, m)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--runs', type=positive_int, default=5, help='process-loop runs')
    ap.add_argument('--busy', type=nonnegative_int, default=2,
                    help='CPU-bound processes beside')
    ap.add_argument('--paper-target', nargs=2, type=finite_float, default=(150.0, 120.0),
                    metavar=('X_CM', 'Y_CM'), help="tag in the paper's frame")
    ap.add_argument('--alpha', type=float, default=0.5)
    ap.add_argument('--rtf', type=positive_float, default=20.0, help='real-time factor')
    ap.add_argument('--timeout', type=positive_float, default=180.0,
                    help='wall seconds one run may take')
    ap.add_argument('--log-dir', type=Path, default=None,
                    help="keep the nodes' logs here (run-<i>/<node>.log); default: a temp dir")
    ap.add_argument('--stall', action='append', default=[], metavar='NODE:SECONDS:EVERY',
                    help='diagnosis: freeze NODE (SIGSTOP, then SIGCONT) for SECONDS of wall '
                         'clock every EVERY seconds, the way CPU starvation freezes a process '
                         '(repeatable)')
    ap.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                    help='extra node parameter, e.g. wmr_sim.command_lease=1.0 (repeatable)')
    args = ap.parse_args(argv)
    problem = args.log_dir and output_problem(args.log_dir, '--log-dir', make_dirs=True)
    if problem:
        ap.error(problem)
    if args.runs < 1 or args.busy < 0:
        ap.error('--runs must be >= 1 and --busy >= 0')
    from rfid_bringup.system import check_overrides, parse_overrides, sim_system
    try:
        args.overrides = parse_overrides(args.set)
        check_overrides(args.overrides, sim_system())
    except ValueError as err:
        ap.error(str(err))
    stalls = []
    for item in args.stall:
        try:
            node, seconds, every = item.split(':')
            stalls.append((node, float(seconds), float(every)))
        except ValueError:
            ap.error(f'--stall wants NODE:SECONDS:EVERY, got {item!r}')
        if not 0.0 < stalls[-1][1] < stalls[-1][2]:
            ap.error(f'--stall {item}: 0 < SECONDS < EVERY')
    args.stalls = stalls
    return args


def _windows(pairs) -> list[tuple[float, float]]:
    return [(float(h), float(d)) for h, d in pairs]


def _same(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> tuple[bool, float]:
    """Same number of windows, each within TOLERANCE; the largest difference."""
    if len(a) != len(b) or not a:
        return not a and not b, math.inf if a or b else 0.0
    diff = max(max(abs(x - y) for x, y in zip(wa, wb, strict=True))
               for wa, wb in zip(a, b, strict=True))
    return diff <= TOLERANCE, diff


class Staller:
    """Freezes processes of a running system now and then (SIGSTOP / SIGCONT by PID)."""

    def __init__(self, system, stalls) -> None:
        self._system = system
        self._stalls = stalls
        self._done = threading.Event()
        self.count = 0
        self._threads = [threading.Thread(target=self._run, args=s, daemon=True)
                         for s in stalls]
        for t in self._threads:
            t.start()

    def _run(self, name: str, seconds: float, every: float) -> None:
        while not self._done.wait(every - seconds):
            proc = self._system.procs.get(name)
            if proc is None or proc.poll() is not None:
                continue
            os.kill(proc.pid, signal.SIGSTOP)
            try:
                self._done.wait(seconds)
            finally:
                os.kill(proc.pid, signal.SIGCONT)
            self.count += 1

    def stop(self) -> None:
        self._done.set()
        for t in self._threads:
            t.join()


def run_once(context, target, args, log_dir: Path) -> dict[str, object]:
    """One process loop; its windows, outcome, simulated duration and exit codes."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from rfid_bringup.approach_monitor import ApproachMonitor
    from rfid_bringup.bringup import System
    from rfid_bringup.system import sim_system, START_ORDER
    from rfid_ros.testing import spin_until

    tx, ty = target
    monitor = ApproachMonitor(context=context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('target_x', value=tx),
        Parameter('target_y', value=ty), Parameter('quiet', value=True)])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(monitor)
    from rfid_interfaces.msg import MotionCommand
    commands: list[str] = []

    def note(msg: MotionCommand) -> None:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        kind = 'MOVE' if msg.mode == MotionCommand.MOVE else 'STOP'
        commands.append(f'{t:9.3f} (received {monitor.get_clock().now().nanoseconds * 1e-9:9.3f})'
                        f' {kind} {msg.heading:+.3f} {msg.distance:.3f} {msg.duration:g}'
                        f' {msg.reason}')

    monitor.create_subscription(MotionCommand, 'cmd_motion', note, 50)
    # The reader's RSSI noise off (unless --set says otherwise), as the evaluator's: each
    # scan is then a function of the pose, which is what the replay compares.
    overrides = {node: dict(values) for node, values in (args.overrides or {}).items()}
    overrides.setdefault('rfid_reader', {}).setdefault('sim.rssi_noise_db', 0.0)
    specs = sim_system(tx, ty, alpha=args.alpha, real_time_factor=args.rtf,
                       overrides=overrides)
    problem = ''
    codes: dict[str, int] = {}
    t0 = time.monotonic()
    try:
        with System(specs, log_dir=log_dir, env=dict(os.environ)) as system:
            system.start('wmr_sim')
            if not spin_until(executor, lambda: monitor.connected, 60.0):
                problem = 'base never seen'
            for name, topic in START_ORDER:
                if problem:
                    break
                system.start(name)
                if not spin_until(executor, lambda t=topic: monitor.count_publishers(t) >= 1,
                                   90.0):
                    problem = f'{name} never published {topic}'
            staller = Staller(system, args.stalls) if args.stalls and not problem else None
            try:
                if not problem:
                    spin_until(executor,
                                lambda: monitor.done or not all(system.alive().values()),
                                args.timeout)
                    dead = [n for n, up in system.alive().items() if not up]
                    if dead:
                        problem = 'died: ' + ', '.join(dead)
                    elif not monitor.done:
                        problem = f'not over after {args.timeout:.0f} s wall'
            finally:
                if staller is not None:
                    staller.stop()
            codes = system.stop()
    finally:
        executor.shutdown()
        monitor.destroy_node()
    (log_dir / 'commands.txt').write_text('\n'.join(commands) + '\n')
    record = monitor.record
    windows = _windows((w.heading, w.distance) for w in record.windows)
    sim_duration = (record.windows[-1].time if record.windows else math.nan)
    return {'windows': windows, 'outcome': record.outcome, 'problem': problem,
            'scan_poses': record.scan_poses(),
            'codes': codes, 'wall': time.monotonic() - t0, 'last_window_t': sim_duration,
            'final_range': record.final_true_range if record.windows else math.nan}


def start_busy(n: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, '-c', BUSY], stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for _ in range(n)]


def stop_busy(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(5.0)
        except subprocess.TimeoutExpired:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random(os.getpid()).randint(1, 100)))
    import rclpy

    from rfid_core.units import paper_xy_to_base
    from rfid_eval.evaluate import Evaluator, Scenario

    target = paper_xy_to_base(*args.paper_target)
    # The reader's RSSI noise off, as the processes' (run_once).
    evaluator = Evaluator(Scenario(alpha=args.alpha, rssi_noise_db=0.0))
    headless = evaluator.run(target)
    expected = _windows((w.heading, w.distance) for w in headless.log)
    root = args.log_dir or Path(tempfile.mkdtemp(prefix='check_under_load-'))
    print(f'case {args.paper_target[0]:g} {args.paper_target[1]:g} cm (base frame '
          f'{target[0]:.3f}, {target[1]:.3f} m), alpha {args.alpha}, rtf {args.rtf:g}, '
          f'{args.busy} busy processes, ROS_DOMAIN_ID {os.environ["ROS_DOMAIN_ID"]}, '
          f'logs in {root}', flush=True)
    print(f'headless run: {len(expected)} windows, {headless.outcome}: '
          + ' '.join(f'({h:+.3f}, {d:.3f})' for h, d in expected), flush=True)
    busy = start_busy(args.busy)
    print('busy PIDs: ' + ' '.join(str(p.pid) for p in busy), flush=True)
    results = []
    try:
        for i in range(1, args.runs + 1):
            context = rclpy.Context()
            rclpy.init(context=context)
            try:
                r = run_once(context, target, args, root / f'run-{i}')
            finally:
                rclpy.try_shutdown(context=context)
            replayed = evaluator.replay(target, r['scan_poses'])
            end = replayed[-1] if replayed else None
            moves = _windows((c.heading, c.distance) for c in replayed if c is not None and c.move)
            same, diff = _same(r['windows'], moves)
            first, _ = _same(r['windows'][:1], expected[:1])
            r['same'] = (same and first and end is not None and not end.move
                         and end.outcome == r['outcome'] == headless.outcome
                         and not r['problem'])
            r['diff'], r['replayed'] = diff, len(moves)
            results.append(r)
            print(f'run {i}: {len(r["windows"])} windows, {r["outcome"]}, '
                  f'{"same" if r["same"] else "DIFFERENT"} {r["problem"]}', flush=True)
    finally:
        stop_busy(busy)
    print()
    print('| run | windows (nodes) | windows (replay) | max |diff| | outcome | '
          'last window at (sim s) | wall (s) | exit codes | same |')
    print('|---|---|---|---|---|---|---|---|---|')
    for i, r in enumerate(results, 1):
        codes = ','.join(f'{v}' for v in r['codes'].values()) or '-'
        print(f'| {i} | {len(r["windows"])} | {r["replayed"]} | {r["diff"]:.1e} | '
              f'{r["outcome"]}{" (" + r["problem"] + ")" if r["problem"] else ""} | '
              f'{r["last_window_t"]:.1f} | {r["wall"]:.0f} | {codes} | '
              f'{"yes" if r["same"] else "NO"} |')
    ok = sum(r['same'] for r in results)
    print(f"\n{ok} of {len(results)} runs commanded what the evaluator's modules do")
    return 0 if ok == len(results) else 1


if __name__ == '__main__':
    sys.exit(main())
