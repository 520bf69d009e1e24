#!/usr/bin/env python3
"""Figures of the LLRP backend against llrpkit's emulator (a test requirement).

``scan``: how long a scan takes with ``pointing: ports`` (an antenna per scan angle on an LLRP
reader, no motion) against ``pointing: base`` (the robot turns in place to each angle and
back), both in simulated time through the project's own decision cores, ROS-free: the reader
core (both), the motion executor's core and the simulated differential drive (base), at the
robot file's turn limits; the ports scan reads through the LLRP backend and the emulator, and
the wall time of those reads is printed too (it must fit the read period).

``link``: how long the backend takes to notice a dead link (the connection cut, or a reader
that goes silent with the TCP link up) and to read again once the reader is back.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for _pkg in ('rfid_core', 'rfid_reader_driver', 'rfid_motion', 'wmr_sim',
             os.path.join('rfid_reader_driver', 'test')):
    sys.path.insert(0, os.path.join(_ROOT, _pkg))

from llrp_rig import Loop, PhysicsEmulator, Proxy  # noqa: E402

from rfid_core.cli import positive_int  # noqa: E402
from rfid_core.kinematics import Pose2D  # noqa: E402
from rfid_core.sensor_model import RangeTableModel  # noqa: E402
from rfid_motion import executor_core as ex  # noqa: E402
from rfid_reader_driver.arbitration import Command as ReaderCommand  # noqa: E402
from rfid_reader_driver.arbitration import MOVE  # noqa: E402
from rfid_reader_driver.backend import ReadResult, ReadStatus  # noqa: E402
from rfid_reader_driver.llrp_backend import LlrpBackend  # noqa: E402
from rfid_reader_driver.pointing import TurnReport  # noqa: E402
from rfid_reader_driver.reader_core import (  # noqa: E402
    PublishRead,
    ReaderCore,
    Settings,
    TurnBase,
)
from wmr_sim.diff_drive import DiffDriveBase, DriveLimits  # noqa: E402

EPC = 'E28011606000020663A1B2C3'
OFFSET = 18.0
READ_PERIOD = 0.1   # the reader node's default
DT = 0.01           # simulation step (s)
# The robot file's reader and executor settings (rfid_bringup/config/robot.yaml).
ROBOT = Settings(tolerance=0.03, timeout=8.0, turn_duration=6.0, scan_pause=2.0)
EXECUTOR = ex.ExecutorConfig(max_angular_speed=0.8, angular_accel=1.5, max_linear_speed=0.2,
                             linear_accel=0.5)
# A TurtleBot 4-like base (the closed-loop robot-file test's).
BASE = DriveLimits(wheel_separation=0.235, max_wheel_speed=0.3, max_wheel_accel=1.0,
                   cmd_timeout=0.5)


class Always:
    """A backend for the base-pointed scan: the reads answer at once (only the motion is
    timed)."""

    def read(self, intensity_db: float, angle: float) -> ReadResult:
        return ReadResult(ReadStatus.OK, False)

    def health(self):
        from rfid_reader_driver.backend import BackendHealth
        return BackendHealth()

    def close(self) -> None:
        pass


def _durations(log: dict[int, list[float]]) -> list[float]:
    return [max(ts) - min(ts) for ts in log.values() if len(ts) >= 2]


def base_scans(scans: int) -> tuple[list[float], list[float]]:
    """Scan times and scan-to-scan periods (s, simulated) with base pointing."""
    model = RangeTableModel()
    core = ReaderCore(model.plan, Always(), 'base', ROBOT)
    core.executor_reports(True)
    executor = ex.ExecutorCore(EXECUTOR)
    executor.liveliness(1, 1)
    base = DiffDriveBase(BASE)
    first: dict[int, float] = {}
    last: dict[int, float] = {}
    done: list[float] = []
    now, next_read, next_tick = 0.0, 0.0, 0.0
    while len(done) < scans + 1 and now < 600.0:
        base.step(now, DT)
        if next_tick <= now + 1e-9:
            next_tick += EXECUTOR.dt
            pose = base.odom_pose
            out = executor.odom(pose, now, now, base.linear_velocity, base.angular_velocity)
            out += executor.tick(now)
            core.on_odom(pose.yaw, (base.linear_velocity, 0.0, base.angular_velocity))
            for a in out:
                if isinstance(a, ex.Velocity):
                    base.cmd_vel(a.linear, a.angular, now)
                elif isinstance(a, ex.Result):
                    core.on_motion_result(TurnReport(a.status, a.stamp, a.scan_id, a.heading,
                                                     a.distance, a.duration), now)
        if next_read <= now + 1e-9:
            next_read += READ_PERIOD
            for a in core.tick(now):
                if isinstance(a, TurnBase):
                    first.setdefault(a.scan_id, now)
                    core.on_command(ReaderCommand(MOVE, a.stamp, a.heading, 0.0, a.duration,
                                                  a.scan_id, a.reason), now)
                    for b in executor.command(ex.Command(ex.MOVE, a.stamp, a.heading, 0.0,
                                                         a.duration, b'reader', a.scan_id),
                                              now):
                        if isinstance(b, ex.Velocity):
                            base.cmd_vel(b.linear, b.angular, now)
                elif isinstance(a, PublishRead):
                    first.setdefault(a.slot.scan_id, now)
                    if a.result.status != ReadStatus.OK:
                        raise SystemExit(f'base scan failed: {a.result.error}')
                    if a.slot.index == a.slot.count - 1:
                        last[a.slot.scan_id] = now
                        done.append(now)
        now += DT
    # The first scan starts at the robot's first odometry; skip it (a warm-up).
    ids = sorted(last)[1:scans + 1]
    times = [last[i] - first[i] for i in ids]
    periods = [b - a for a, b in zip(done[1:], done[2:], strict=False)]
    return times, periods


def ports_scans(scans: int) -> tuple[list[float], list[float], list[float]]:
    """Scan times (simulated), scan-to-scan periods and the wall time of each scan's reads
    with pointing ports through the LLRP backend and the emulator."""
    model = RangeTableModel()
    loop = Loop()
    pose = Pose2D(0.0, 0.0, 0.0)
    from rfid_reader_driver.sim_backend import SimBackend
    sim = SimBackend(model, 1.4, -0.6, EPC, lambda: pose)
    ports = {a: i + 1 for i, a in enumerate(model.plan.angles)}
    angle_of = {p: a for a, p in ports.items()}

    def answer(port: int, dbm: float) -> tuple[bool, float]:
        r = sim.read(dbm - OFFSET, angle_of[port])
        return r.found, r.rssi if r.found else -90.0
    emu = PhysicsEmulator(EPC, answer)
    loop.run(emu.start())
    backend = LlrpBackend('127.0.0.1', emu.port, EPC, OFFSET, ports=ports)
    core = ReaderCore(model.plan, backend, 'ports', Settings(scan_when_still=False))
    first: dict[int, float] = {}
    last: dict[int, float] = {}
    wall: dict[int, float] = {}
    done: list[float] = []
    now = 0.0
    try:
        while len(done) < scans:
            t0 = time.monotonic()
            for a in core.tick(now):
                if isinstance(a, PublishRead):
                    first.setdefault(a.slot.scan_id, now)
                    if a.result.status != ReadStatus.OK:
                        raise SystemExit(f'ports scan failed: {a.result.error}')
                    wall[a.slot.scan_id] = wall.get(a.slot.scan_id, 0.0) + time.monotonic() - t0
                    if a.slot.index == a.slot.count - 1:
                        # The last read is out one period after it began.
                        last[a.slot.scan_id] = now + READ_PERIOD
                        done.append(now + READ_PERIOD)
            now += READ_PERIOD
    finally:
        backend.close()
        loop.run(emu.stop())
        loop.close()
    times = [last[i] - first[i] for i in sorted(last)]
    periods = [b - a for a, b in zip(done, done[1:], strict=False)]
    return times, periods, [wall[i] for i in sorted(last)]


def _stats(xs: list[float]) -> str:
    if not xs:
        return 'none'
    return (f'median {statistics.median(xs):.2f} s, min {min(xs):.2f}, max {max(xs):.2f} '
            f'(n={len(xs)})')


def scan_figures(scans: int) -> None:
    base_t, base_p = base_scans(scans)
    # A base-pointed scan is timed from its first turn, and its first read waits for it.
    ports_t, ports_p, ports_wall = ports_scans(scans)
    # A ports scan's reads each take a read period: first read to the end of the last.
    print(f'plan: 4 intensities x 3 angles = 12 reads, read_period {READ_PERIOD} s')
    print(f'base pointing  scan time: {_stats(base_t)}; scan to scan {_stats(base_p)}')
    print(f'ports pointing scan time: {_stats(ports_t)}; scan to scan {_stats(ports_p)}')
    print(f'ports pointing, wall time of the 12 LLRP reads: {_stats(ports_wall)}')
    speedup = statistics.median(base_t) / statistics.median(ports_t)
    period = statistics.median(base_p) / statistics.median(ports_p)
    print(f'speed-up (median scan time): {speedup:.1f}x; scan to scan {period:.1f}x')


def link_figures(trials: int) -> None:
    loop = Loop()
    emu = PhysicsEmulator(EPC, lambda port, dbm: (True, -50.0))
    loop.run(emu.start())
    proxy = Proxy(emu.port)
    backend = LlrpBackend('127.0.0.1', proxy.port, EPC, OFFSET, ports=1)
    noticed = {'cut': [], 'silent': []}
    resumed = []

    def wait(condition, limit=10.0) -> float:
        t0 = time.monotonic()
        while not condition():
            if time.monotonic() - t0 > limit:
                raise SystemExit('timed out')
            time.sleep(0.005)
        return time.monotonic() - t0
    try:
        for _ in range(trials):
            for kind in ('cut', 'silent'):
                assert backend.read(12.0, 0.0).status == ReadStatus.OK
                if kind == 'cut':
                    proxy.refuse = True
                    t0 = time.monotonic()
                    proxy.cut()
                else:
                    t0 = time.monotonic()
                    proxy.silent = True
                wait(lambda: not backend.health().connected)
                noticed[kind].append(time.monotonic() - t0)
                time.sleep(0.5)
                proxy.refuse, proxy.silent = False, False
                t1 = time.monotonic()
                wait(lambda: backend.health().connected
                     and backend.read(12.0, 0.0).status == ReadStatus.OK)
                resumed.append(time.monotonic() - t1)
    finally:
        backend.close()
        proxy.close()
        loop.run(emu.stop())
        loop.close()
    print('defaults: keepalive 0.25 s, link_timeout 1.0 s, backoff 0.1 .. 1 s')
    print(f'connection cut: noticed in {_stats(noticed["cut"])}')
    print(f'reader silent (TCP up): noticed in {_stats(noticed["silent"])}')
    print(f'reader back: reading again in {_stats(resumed)}')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('what', choices=('scan', 'link', 'all'))
    parser.add_argument('--scans', type=positive_int, default=5)
    parser.add_argument('--trials', type=positive_int, default=5)
    args = parser.parse_args(argv)
    if args.what in ('scan', 'all'):
        scan_figures(args.scans)
    if args.what in ('link', 'all'):
        link_figures(args.trials)
    return 0


if __name__ == '__main__':
    sys.exit(main())
