#!/usr/bin/env python3
"""Soak the installed localizer_node: reads at a high rate for a fixed time, figures out.

The localizer runs as its own process, started the way `ros2 run` starts it (its installed
YAML, a namespace of its own); this process publishes complete scans (the plan of that YAML's
sensor.*) of a tag at a random place in the read field (noise-free codes of its sensor model),
a share of malformed reads between them (NaN angle, unknown status, wrong count, index out of
range, unknown intensity: reads the localizer must drop) and standing-still odometry, and it
listens to rfid/estimate and /diagnostics. It prints one table: reads sent; reads dropped,
accepted into complete scans, and the rest (lost on the way or in scans that never completed),
from the localizer's /diagnostics counters; estimates out; the latency from a scan's last read
to its estimate (median, p99); the backlog, sampled every second, as scans sent minus
estimates received (unanswered) and that minus the scans the localizer gave up as incomplete
(scans still queued, or lost whole on the way); and the localizer's resident memory at the start,
middle and end. Nothing is asserted: the figures are for reading.

    source scripts/env.sh
    python3 scripts/soak_localizer.py --duration 60 --rate 1000
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import random
import statistics
import sys
import tempfile
import threading
import time

from ament_index_python.packages import get_package_share_directory
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from rfid_bringup.bringup import System
from rfid_bringup.system import NodeSpec
from rfid_core.cli import nonnegative_int, output_problem, positive_float, positive_int, share
from rfid_interfaces.msg import RfidRead, TargetEstimate
from rfid_localizer.calibration import load_params_yaml
from rfid_localizer.localizer_node import PARAMS
from rfid_ros.sensor_params import sensor_model_from

NODE_NAME = 'rfid_localizer'
# Localizer counters of scans that were assembled whole (then estimated or refused).
COMPLETED_SCAN_COUNTERS = ('estimates', 'odom_lag', 'moving_scans', 'bad_estimates')
MALFORMED = ('nan_angle', 'bad_status', 'wrong_count', 'index_out_of_range',
             'unknown_intensity')


def rss_kib(pid: int) -> int | None:
    """VmRSS of process ``pid`` (KiB), None once it is gone."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def percentile(values: list[float], q: float) -> float:
    """The q-quantile (0..1) of ``values``, nearest rank; NaN for none."""
    if not values:
        return math.nan
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))]


class Feeder(Node):
    """Publishes reads and odometry; collects estimates and the localizer's diagnostics."""

    def __init__(self, namespace: str, context) -> None:
        super().__init__('soak_feeder', namespace=namespace, context=context)
        self.reads = self.create_publisher(RfidRead, 'rfid/reads', 100)
        self.odom = self.create_publisher(Odometry, 'odom', 10)
        self.lock = threading.Lock()
        self.scan_sent: dict[int, float] = {}
        self.latencies: list[float] = []
        self.estimates = 0
        self.found = 0
        self.counters: dict[str, int] = {}
        self.diagnostics = 0
        # The status of the localizer in this namespace: by its fully qualified name.
        self._diag_name = f'{namespace.strip("/")}/{NODE_NAME}: localizer'
        self.create_subscription(TargetEstimate, 'rfid/estimate', self._on_estimate, 100)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)

    def _on_estimate(self, msg: TargetEstimate) -> None:
        now = time.monotonic()
        with self.lock:
            self.estimates += 1
            self.found += bool(msg.found)
            sent = self.scan_sent.pop(msg.scan_id, None)
            if sent is not None:
                self.latencies.append(now - sent)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name != self._diag_name:
                continue
            counters = {}
            for kv in status.values:
                if kv.key.startswith('count.'):
                    try:
                        counters[kv.key[len('count.'):]] = int(kv.value)
                    except ValueError:
                        pass
            with self.lock:
                self.counters = counters
                self.diagnostics += 1

    def stamp(self):
        return self.get_clock().now().to_msg()

    def publish_odom(self) -> None:
        msg = Odometry()
        msg.header.stamp = self.stamp()
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_link'
        msg.pose.pose.orientation.w = 1.0
        self.odom.publish(msg)


class Scans:
    """Reads of complete scans of random tags, with malformed reads mixed in."""

    def __init__(self, bad_share: float, seed: int) -> None:
        # The installed YAML's sensor.*, as the localizer process runs with them: its scan
        # plan (e.g. sensor.levels) decides how many reads a complete scan has.
        values = {p.name: p.default for p in PARAMS}
        values.update(load_params_yaml(Path(get_package_share_directory('rfid_localizer'))
                                       / 'config' / 'localizer_node.yaml'))
        self.model = sensor_model_from(values)
        self.plan = self.model.plan
        self.order = self.plan.read_order()
        self.rng = random.Random(seed)
        self.bad_share = bad_share
        self.scan_id = 0
        self.index = self.plan.n_reads
        self.code = None
        self.malformed = 0

    def _new_scan(self) -> None:
        self.scan_id += 1
        self.index = 0
        r = self.rng.uniform(0.3, 0.9 * self.model.max_range)
        b = self.rng.uniform(-1.2, 1.2)
        found = self.model.p_found(np.array([r * math.cos(b)]), np.array([r * math.sin(b)]))
        self.code = found[0] > 0.5

    def next(self, stamp) -> tuple[RfidRead, bool]:
        """The next read, and whether it ends a scan."""
        if self.rng.random() < self.bad_share:
            return self._malformed(stamp), False
        if self.index >= self.plan.n_reads:
            self._new_scan()
        i, j = self.order[self.index]
        msg = RfidRead(scan_id=self.scan_id, index=self.index, count=self.plan.n_reads,
                       intensity_db=float(self.plan.intensities_db[i]),
                       angle=float(self.plan.angles[j]), status=RfidRead.STATUS_OK,
                       found=bool(self.code[i, j]), rssi=math.nan)
        msg.header.stamp = stamp
        msg.header.frame_id = 'base_link'
        self.index += 1
        return msg, self.index == self.plan.n_reads

    def _malformed(self, stamp) -> RfidRead:
        self.malformed += 1
        kind = self.rng.choice(MALFORMED)
        msg = RfidRead(scan_id=self.scan_id, index=0, count=self.plan.n_reads,
                       intensity_db=float(self.plan.intensities_db[0]),
                       angle=float(self.plan.angles[self.order[0][1]]),
                       status=RfidRead.STATUS_OK, rssi=math.nan)
        msg.header.stamp = stamp
        if kind == 'nan_angle':
            msg.angle = math.nan
        elif kind == 'bad_status':
            msg.status = 7
        elif kind == 'wrong_count':
            msg.count = self.plan.n_reads + 1
        elif kind == 'index_out_of_range':
            msg.index = self.plan.n_reads
        else:
            msg.intensity_db = 99.0
        return msg


def _wait(condition, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


def soak(args: argparse.Namespace) -> dict[str, object]:
    """Run the soak; return the figures."""
    namespace = f'/soak_{os.getpid()}'
    spec = NodeSpec('rfid_localizer', 'localizer_node', NODE_NAME, 'localizer_node.yaml',
                    {'method': args.method}, (('__ns', namespace),))
    total = args.reads if args.reads is not None else int(round(args.duration * args.rate))
    scans = Scans(args.bad_share, args.seed)
    context = rclpy.Context()
    rclpy.init(context=context)
    feeder = Feeder(namespace, context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(feeder)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    log_dir = Path(args.log_dir) if args.log_dir else Path(tempfile.mkdtemp(prefix='soak_'))
    system = System([spec], log_dir=log_dir)
    figures: dict[str, object] = {}
    try:
        system.start()
        pid = system.procs[NODE_NAME].pid
        ready = _wait(lambda: feeder.reads.get_subscription_count() > 0
                      and feeder.diagnostics > 0, args.startup_timeout)
        if not ready:
            raise RuntimeError(f'localizer_node did not come up within {args.startup_timeout} '
                               f's (log in {log_dir})')
        rss = {'start': rss_kib(pid)}
        backlog: list[int] = []
        unresolved: list[int] = []
        period = 1.0 / args.rate
        odom_every = max(1, int(round(args.rate / args.odom_rate)))
        scans_sent = 0
        start = time.monotonic()
        next_sample = start + 1.0
        for n in range(total):
            due = start + n * period
            delay = due - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
            stamp = feeder.stamp()
            msg, last = scans.next(stamp)
            feeder.reads.publish(msg)
            if last:
                scans_sent += 1
                with feeder.lock:
                    feeder.scan_sent[msg.scan_id] = time.monotonic()
                # Odometry past the scan's end lets the localizer estimate at once.
                feeder.publish_odom()
            elif n % odom_every == 0:
                feeder.publish_odom()
            now = time.monotonic()
            if now >= next_sample:
                next_sample += 1.0
                with feeder.lock:
                    unanswered = scans_sent - feeder.estimates
                    backlog.append(unanswered)
                    unresolved.append(unanswered - feeder.counters.get('incomplete_scans', 0))
            if n == total // 2:
                rss['middle'] = rss_kib(pid)
        sent_for = time.monotonic() - start
        # Drain: every scan estimated, and a diagnostics report made after that.
        _wait(lambda: feeder.estimates >= scans_sent, args.drain_timeout)
        seen = feeder.diagnostics
        _wait(lambda: feeder.diagnostics >= seen + 2, 3.0)
        rss['end'] = rss_kib(pid)
        with feeder.lock:
            counters = dict(feeder.counters)
            latencies = list(feeder.latencies)
            estimates = feeder.estimates
            found = feeder.found
        # dropped_reads (the assembler's refusals) and dropped.* (refused before it).
        dropped = sum(v for k, v in counters.items() if k.startswith('dropped'))
        # Scans the localizer completed: estimated, or dropped whole after assembly.
        completed = sum(counters.get(k, 0) for k in COMPLETED_SCAN_COUNTERS)
        incomplete = counters.get('incomplete_scans', 0)
        figures = {
            'duration_s': round(sent_for, 3),
            'rate_hz_asked': args.rate,
            'rate_hz_achieved': round(total / sent_for, 1) if sent_for > 0 else math.nan,
            'reads_sent': total,
            'malformed_sent': scans.malformed,
            'scans_sent': scans_sent,
            'reads_per_scan': scans.plan.n_reads,
            'reads_dropped': dropped,
            'reads_in_complete_scans': completed * scans.plan.n_reads,
            'reads_unaccounted': total - dropped - completed * scans.plan.n_reads,
            'scans_completed': completed,
            'incomplete_scans': incomplete,
            'estimates_counted': counters.get('estimates', 0),
            'estimates_out': estimates,
            'estimates_found': found,
            'latency_median_ms': round(1e3 * statistics.median(latencies), 3)
            if latencies else math.nan,
            'latency_p99_ms': round(1e3 * percentile(latencies, 0.99), 3),
            'backlog_max': max(backlog, default=0),
            'backlog_samples': backlog,
            'backlog_final': scans_sent - estimates,
            'unresolved_samples': unresolved,
            'unresolved_final': scans_sent - estimates - incomplete,
            'rss_kib': rss,
            'localizer_counters': counters,
            'log_dir': str(log_dir),
        }
    finally:
        system.stop()
        executor.shutdown()
        # The spinning thread must be gone before its node and context are.
        spinner.join(timeout=5.0)
        feeder.destroy_node()
        rclpy.try_shutdown(context=context)
    return figures


def _samples(values: list[int]) -> str:
    shown = values if len(values) <= 12 else values[:6] + ['...'] + values[-5:]
    return ' '.join(str(v) for v in shown) or '-'


def print_table(f: dict[str, object]) -> None:
    rss = f['rss_kib']
    rows = [
        ('duration (s)', f['duration_s']),
        ('rate asked / achieved (reads/s)', f'{f["rate_hz_asked"]:g} / {f["rate_hz_achieved"]}'),
        ('reads sent (malformed)', f'{f["reads_sent"]} ({f["malformed_sent"]})'),
        ('scans sent', f['scans_sent']),
        ('reads dropped by the localizer', f['reads_dropped']),
        ('reads accepted into complete scans', f['reads_in_complete_scans']),
        ('reads lost or in incomplete scans', f['reads_unaccounted']),
        ('scans completed / incomplete', f'{f["scans_completed"]} / {f["incomplete_scans"]}'),
        ('estimates out (received / counted)',
         f'{f["estimates_out"]} / {f["estimates_counted"]}'),
        ('estimates with the tag found', f['estimates_found']),
        ('latency scan end -> estimate (ms)',
         f'median {f["latency_median_ms"]}, p99 {f["latency_p99_ms"]}'),
        ('unanswered: scans - estimates (1 s)', _samples(f['backlog_samples'])),
        ('unanswered - incomplete (1 s)', _samples(f['unresolved_samples'])),
        ('unanswered max / after drain', f'{f["backlog_max"]} / {f["backlog_final"]}'),
        ('unanswered - incomplete after drain', f['unresolved_final']),
        ('localizer RSS start/middle/end (KiB)',
         f'{rss.get("start")} / {rss.get("middle")} / {rss.get("end")}'),
    ]
    width = max(len(k) for k, _ in rows)
    print(f'{"figure":<{width}}  value')
    print(f'{"-" * width}  {"-" * 30}')
    for key, value in rows:
        print(f'{key:<{width}}  {value}')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument('--duration', type=positive_float, default=60.0,
                        help='seconds of reads; with --rate sets the read count')
    parser.add_argument('--rate', type=positive_float, default=1000.0,
                        help='reads per second')
    parser.add_argument('--reads', type=positive_int, default=None,
                        help='number of reads to send (default duration * rate)')
    parser.add_argument('--bad-share', type=share, default=0.05,
                        help='share of malformed reads among those sent')
    parser.add_argument('--odom-rate', type=positive_float, default=50.0,
                        help='odometry messages per second')
    parser.add_argument('--method', default='fused', choices=('grid', 'ml', 'fused'))
    parser.add_argument('--seed', type=nonnegative_int, default=1)
    parser.add_argument('--startup-timeout', type=positive_float, default=30.0)
    parser.add_argument('--drain-timeout', type=positive_float, default=10.0,
                        help='how long to wait for the last estimates after sending (s)')
    parser.add_argument('--log-dir', default='', help="directory of the localizer's log")
    parser.add_argument('--json', default='', help='also write the figures to this file')
    args = parser.parse_args(argv)
    problem = (args.json and output_problem(args.json, '--json')) or (
        args.log_dir and output_problem(args.log_dir, '--log-dir', make_dirs=True))
    if problem:
        parser.error(problem)
    if not (args.duration > 0.0 and args.rate > 0.0 and 0.0 <= args.bad_share < 1.0
            and args.odom_rate > 0.0) or (args.reads is not None and args.reads < 1):
        parser.error('duration, rate, odom-rate and reads must be positive, bad-share in [0, 1)')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    figures = soak(args)
    print_table(figures)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
