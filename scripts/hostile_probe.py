#!/usr/bin/env python3
"""Hostile probes of the installed nodes: what each bad input did (issue 16's inputs).

Starts installed executables as processes (bounded: every probe has a wall-clock limit, the
whole run a few minutes) on loopback only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and a
ROS_DOMAIN_ID of its own, sends them bad start parameters, commands and reads stamped far in
the past and future, runtime parameter changes, a second planner and ``fault_statuses:=[]``,
a faulty base and faulty odometry (inverted, stuck, jumps, stale stamps, two frames, a bogus
twist, no subscriber, a planner that hangs beside another writer), bag_recorder under faults
(SIGKILL, repeated identical messages, a full disk) and hostile robot files (aliases, tabs,
NUL, wrong shapes, typed values), and prints one line per probe: what was sent, what the node
did (exit code, counters from /diagnostics, whether it stayed alive) and PASS or FAIL against
what the contract says it should do. It reports what happens on the code it runs against; it
fixes nothing.

Run it in a shell that sourced scripts/env.sh. Exit status: 0 if every probe passed.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import math
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import tempfile
import time

from rfid_core.cli import output_problem

LIMIT = 20.0  # wall seconds any one wait may take


def _domain() -> str:
    return str(random.Random(os.getpid() ^ int(time.time())).randint(101, 200))


class Probe:
    """A node process started for probing, its log, and its exit."""

    def __init__(self, package: str, executable: str, args: list[str], log_dir: Path,
                 tag: str) -> None:
        from rfid_bringup.bringup import resolve_executable
        self.log = log_dir / f'{tag}.log'
        self.out = open(self.log, 'wb')
        self.proc = subprocess.Popen([str(resolve_executable(package, executable)), *args],
                                     stdout=self.out, stderr=subprocess.STDOUT)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def wait(self, timeout: float) -> int | None:
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            if self.wait(10.0) is None:
                self.proc.kill()
        code = self.proc.wait()
        self.out.close()
        return code

    def text(self) -> str:
        if not self.out.closed:
            self.out.flush()
        return self.log.read_text(errors='replace')

    def last_line(self) -> str:
        lines = [ln for ln in self.text().splitlines() if ln.strip()]
        return lines[-1][:110] if lines else ''


class Watcher:
    """An rclpy node of the probe: /diagnostics per status name, ground truth, publishers."""

    def __init__(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        rclpy.init()
        self.node = rclpy.create_node('hostile_probe')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.status: dict[str, object] = {}
        self.pose = None
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.node.create_subscription(PoseStamped, 'ground_truth/pose', self._on_pose, 10)

    def _on_diag(self, msg) -> None:
        for s in msg.status:
            self.status[s.name] = s

    def _on_pose(self, msg) -> None:
        self.pose = (msg.pose.position.x, msg.pose.position.y,
                     msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)

    def spin(self, condition: Callable[[], bool], timeout: float = LIMIT) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return condition()

    def counters(self, name: str) -> dict[str, str]:
        s = self.status.get(name)
        return {} if s is None else {kv.key: kv.value for kv in s.values}

    def level(self, name: str) -> int | None:
        s = self.status.get(name)
        if s is None:
            return None
        lv = s.level
        return lv[0] if isinstance(lv, (bytes, bytearray)) else int(lv)

    def close(self) -> None:
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()


RESULTS: list[tuple[str, str, bool]] = []


def report(sent: str, did: str, ok: bool) -> None:
    RESULTS.append((sent, did, ok))
    print(f'{"PASS" if ok else "FAIL"} | {sent} | {did}', flush=True)


def _config(package: str, name: str) -> str:
    from ament_index_python.packages import get_package_share_directory
    return str(Path(get_package_share_directory(package)) / 'config' / name)


def start_probes(log_dir: Path) -> None:
    """Bad start parameters: the contract is a reason on the console and exit 2."""
    cases = [
        ('rfid_reader_driver', 'reader_node', ['--ros-args', '-p', 'read_period'],
         'reader_node -p read_period (no value)'),
        ('rfid_reader_driver', 'reader_node', ['--ros-args', '--params-file',
                                                '/nonexistent.yaml'],
         'reader_node --params-file /nonexistent.yaml'),
        ('rfid_motion', 'motion_executor', ['--ros-args', '-p', 'max_window:=-1.0'],
         'motion_executor -p max_window:=-1.0'),
        ('rfid_motion', 'motion_executor', ['--ros-args', '-p', 'max_future:=nan'],
         'motion_executor -p max_future:=nan'),
        ('wmr_sim', 'wmr_sim_node', ['--ros-args', '-p', 'cmd_timeout:=-1.0'],
         'wmr_sim_node -p cmd_timeout:=-1.0'),
        ('rfid_localizer', 'localizer_node', ['--ros-args', '-p', 'grid_range_step:=0.001',
                                              '-p', 'grid_bearing_step:=0.0001'],
         'localizer_node grid_range_step:=0.001 grid_bearing_step:=0.0001'),
    ]
    for i, (pkg, exe, args, sent) in enumerate(cases):
        p = Probe(pkg, exe, args, log_dir, f'start-{i}')
        code = p.wait(LIMIT)
        if code is None:
            code = p.stop()
            did = f'still running after {LIMIT:g} s (stopped, exit {code})'
            report(sent, did, False)
            continue
        p.stop()
        traceback = 'Traceback' in p.text()
        did = (f'exit {code}{", traceback" if traceback else ""}: {p.last_line()}')
        report(sent, did, code == 2 and not traceback)


def base_probes(w: Watcher, log_dir: Path) -> None:
    """Commands to a running motion_executor on the simulated base: far-future stamps, an
    over-long MOVE, two planners."""
    from builtin_interfaces.msg import Time as TimeMsg
    from rclpy.node import Node

    from rfid_interfaces.msg import MotionCommand
    from rfid_motion.executor_core import on_simulated_clock
    from rfid_ros.qos import liveliness_qos

    rtf = 5.0
    sim = Probe('wmr_sim', 'wmr_sim_node',
                ['--ros-args', '--params-file', _config('wmr_sim', 'wmr_sim_node.yaml'),
                 '-p', f'real_time_factor:={rtf}'], log_dir, 'wmr_sim')
    # As the bringup runs it on a simulated clock: its delays' allowances rtf times as long.
    clock = [a for k, v in on_simulated_clock(rtf).items() for a in ('-p', f'{k}:={v}')]
    base = Probe('rfid_motion', 'motion_executor',
                 ['--ros-args', '--params-file',
                  _config('rfid_motion', 'motion_executor.yaml'), '-p', 'use_sim_time:=true',
                  *clock], log_dir, 'motion_executor')
    name = 'motion_executor: executor'
    planner = Node('probe_planner', context=w.node.context)
    second = Node('probe_second_planner', context=w.node.context)
    pub = planner.create_publisher(MotionCommand, 'cmd_motion', liveliness_qos(0.5))
    pub2 = second.create_publisher(MotionCommand, 'cmd_motion', liveliness_qos(0.5))
    w.executor.add_node(planner)
    w.executor.add_node(second)
    try:
        if not w.spin(lambda: w.pose is not None and name in w.status
                      and pub.get_subscription_count() >= 1):
            report('motion_executor and wmr_sim_node start', 'no ground truth or diagnostics',
                   False)
            return

        def rejected() -> int:
            return int(w.counters(name).get('count.rejected_commands', 0))

        def send(publisher, stamp: TimeMsg, distance: float = 1.0, duration: float = 10.0,
                 heading: float = 0.0) -> None:
            cmd = MotionCommand(mode=MotionCommand.MOVE, heading=heading, distance=distance,
                                duration=duration)
            cmd.header.stamp = stamp
            publisher.publish(cmd)

        def now_stamp(offset: float = 0.0) -> TimeMsg:
            t = w.pose[2] + offset
            return TimeMsg(sec=int(t), nanosec=int((t - int(t)) * 1e9))

        for sent, stamp, distance, duration in (
                ('MOVE 1 m stamped now + 1e6 s', lambda: now_stamp(1e6), 1.0, 10.0),
                ('MOVE 1 m stamped sec = 2^31 - 1', lambda: TimeMsg(sec=2**31 - 1), 1.0, 10.0),
                ('MOVE 1 m stamped sec = -2^31', lambda: TimeMsg(sec=-2**31), 1.0, 10.0),
                ('MOVE 10 m, 40 s, stamped now', lambda: now_stamp(), 10.0, 40.0)):
            x0, y0, t0 = w.pose
            before = rejected()
            send(pub, stamp(), distance, duration)
            # The robot would be 0.5 m on after 2 s of simulated time.
            w.spin(lambda t0=t0, b=before: w.pose[2] > t0 + 2.0 and rejected() > b)
            moved = math.hypot(w.pose[0] - x0, w.pose[1] - y0)
            did = (f'rejected_commands {before} -> {rejected()}, moved {moved:.2f} m, '
                   f'alive {base.alive()}')
            report(f'motion_executor {sent}', did,
                   rejected() > before and moved < 1e-6 and base.alive())
        # Two planners: both command drives; a base reports ERROR while both are alive.
        send(pub, now_stamp(), 0.1, 2.0)
        send(pub2, now_stamp(), 0.1, 2.0)
        error = w.spin(lambda: w.level(name) == 2, 10.0)
        status = w.status.get(name)
        did = (f'executor diagnostics level {w.level(name)} '
               f'"{status.message if status else ""}", alive {base.alive()}')
        report('motion_executor two writers on cmd_motion, both MOVE 0.1 m', did, error)
    finally:
        w.executor.remove_node(planner)
        w.executor.remove_node(second)
        planner.destroy_node()
        second.destroy_node()
        code = base.stop()
        report('motion_executor SIGINT after the probes', f'exit {code}', code == 0)
        code = sim.stop()
        report('wmr_sim SIGINT after the probes', f'exit {code}', code == 0)


def localizer_probes(w: Watcher, log_dir: Path) -> None:
    """Reads stamped before 1970 and in the far future; a runtime grid change."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    from rfid_interfaces.msg import RfidRead

    loc = Probe('rfid_localizer', 'localizer_node',
                ['--ros-args', '--params-file',
                 _config('rfid_localizer', 'localizer_node.yaml')], log_dir, 'localizer')
    name = 'rfid_localizer: localizer'
    pub = w.node.create_publisher(RfidRead, 'rfid/reads', 50)
    try:
        if not w.spin(lambda: name in w.status, 60.0):
            report('localizer_node start', f'no diagnostics in 60 s: {loc.last_line()}', False)
            return
        for sent, sec in (('a scan whose reads are stamped sec = -100', -100),
                          ('a scan whose reads are stamped sec = 2^31 - 1', 2**31 - 1)):
            for i in range(4):
                r = RfidRead(scan_id=7 + sec % 1000, index=i, count=4, intensity_db=float(i),
                             status=RfidRead.STATUS_OK, found=True, epc='E200', rssi=math.nan)
                r.header.stamp.sec = sec
                pub.publish(r)
            w.spin(lambda: not loc.alive(), 3.0)
            code = loc.proc.poll()
            report(f'localizer {sent}', f'alive {loc.alive()}' + (f', exit {code}' if code
                                                                  is not None else ''),
                   loc.alive())
            if not loc.alive():
                return
        client = w.node.create_client(SetParameters, '/rfid_localizer/set_parameters')
        if not client.wait_for_service(timeout_sec=10.0):
            report('localizer set_parameters', 'service not found', False)
            return
        req = SetParameters.Request(parameters=[
            Parameter('grid_range_step', value=0.001).to_parameter_msg(),
            Parameter('grid_bearing_step', value=0.0001).to_parameter_msg()])
        future = client.call_async(req)
        w.spin(lambda: future.done() or not loc.alive(), LIMIT)
        answer = (', '.join(f'{r.successful} {r.reason!r}' for r in future.result().results)
                  if future.done() else 'no answer')
        report('localizer runtime grid_range_step 0.001, grid_bearing_step 0.0001',
               f'answer: {answer[:80]}; alive {loc.alive()}', future.done() and loc.alive())
    finally:
        w.node.destroy_publisher(pub)
        code = loc.stop()
        report('localizer SIGINT after the probes', f'exit {code}', code == 0)


def planner_probes(w: Watcher, log_dir: Path) -> None:
    """fault_statuses:=[]: either refused at start (exit 2) or 'watch nothing'."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    p = Probe('rfid_mpc_planner', 'planner_node',
              ['--ros-args', '--params-file', _config('rfid_mpc_planner', 'planner_node.yaml'),
               '-p', 'fault_statuses:=[]'], log_dir, 'planner')
    name = 'rfid_planner: planner'
    pub = w.node.create_publisher(DiagnosticArray, '/diagnostics', 10)
    try:
        code = p.wait(3.0)
        if code is not None:
            report('planner_node -p fault_statuses:=[]', f'exit {code}: {p.last_line()}',
                   code == 2)
            return
        w.spin(lambda: name in w.status, LIMIT)
        for _ in range(3):
            pub.publish(DiagnosticArray(status=[DiagnosticStatus(
                level=DiagnosticStatus.ERROR, name='rfid_localizer: localizer')]))
            w.spin(lambda: False, 0.5)
        errors = int(w.counters(name).get('count.callback_errors', 0))
        traceback = 'Traceback' in p.text()
        report('planner_node -p fault_statuses:=[], then /diagnostics ERRORs',
               f'alive {p.alive()}, callback_errors {errors}'
               f'{", traceback in log" if traceback else ""}',
               p.alive() and errors == 0 and not traceback)
    finally:
        w.node.destroy_publisher(pub)
        p.stop()


# A planner in a process of its own (a DDS participant of its own): it sends one MOVE and then
# asserts its liveliness no more, as a hung or killed one; the probe also SIGSTOPs it.
HUNG_PLANNER = """
import time
import rclpy
from rclpy.duration import Duration
from rclpy.qos import LivelinessPolicy, QoSProfile
from rfid_interfaces.msg import MotionCommand
rclpy.init()
node = rclpy.create_node('probe_hung_planner')
pub = node.create_publisher(MotionCommand, 'cmd_motion', QoSProfile(
    depth=10, liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
    liveliness_lease_duration=Duration(seconds=0.3)))
while pub.get_subscription_count() < 1:
    time.sleep(0.05)
time.sleep(0.5)
cmd = MotionCommand(mode=MotionCommand.MOVE, distance=2.0, duration=12.0)
cmd.header.stamp = node.get_clock().now().to_msg()
pub.publish(cmd)
time.sleep(60.0)
"""


class FakeBase:
    """A base played by the probe (wall clock, 50 Hz odometry) that may be faulty: ``mode``
    inverts or drops the commands, ``offset`` jumps the odometry, ``stamp_age`` stamps it in
    the past, ``second_frame`` interleaves a second source, ``twist`` reports a bogus turn
    rate; ``stamped`` chooses the type it takes on cmd_vel (None: it takes nothing)."""

    def __init__(self, node) -> None:
        from nav_msgs.msg import Odometry
        self.node = node
        self.mode = 'ok'
        self.offset = [0.0, 0.0, 0.0]
        self.stamp_age = 0.0
        self.second_frame = False
        self.twist: float | None = None
        self.pose = [0.0, 0.0, 0.0]
        self.v = (0.0, 0.0)
        self._flip = False
        self._sub = None
        self.take(False)
        self._pub = node.create_publisher(Odometry, 'odom', 10)
        self._timer = node.create_timer(0.02, self._step)

    def take(self, stamped: bool | None) -> None:
        from geometry_msgs.msg import Twist, TwistStamped
        if self._sub is not None:
            self.node.destroy_subscription(self._sub)
            self._sub = None
        self.v = (0.0, 0.0)
        if stamped is not None:
            self._sub = self.node.create_subscription(TwistStamped if stamped else Twist,
                                                      'cmd_vel', self._on_cmd, 10)

    def _on_cmd(self, msg) -> None:
        t = getattr(msg, 'twist', msg)
        lin, ang = t.linear.x, t.angular.z
        lin, ang = {'ok': (lin, ang), 'inverted linear': (-lin, ang),
                    'inverted angular': (lin, -ang), 'stuck': (0.0, 0.0)}[self.mode]
        self.v = (lin, ang)

    def _step(self) -> None:
        from nav_msgs.msg import Odometry
        from rclpy.duration import Duration
        dt = 0.02
        x, y, yaw = self.pose
        self.pose = [x + self.v[0] * math.cos(yaw) * dt, y + self.v[0] * math.sin(yaw) * dt,
                     yaw + self.v[1] * dt]
        self._flip = not self._flip
        second = self.second_frame and self._flip
        x, y, yaw = (a + b for a, b in zip(self.pose, self.offset, strict=True))
        if second:
            y += 0.55
        msg = Odometry()
        msg.header.frame_id = 'odom_ekf' if second else 'odom'
        msg.header.stamp = (self.node.get_clock().now()
                            - Duration(seconds=self.stamp_age)).to_msg()
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = (math.sin(yaw / 2.0),
                                                                   math.cos(yaw / 2.0))
        msg.twist.twist.linear.x = self.v[0]
        msg.twist.twist.angular.z = self.v[1] if self.twist is None else self.twist
        self._pub.publish(msg)


def faulty_base_probes(w: Watcher, log_dir: Path) -> None:
    """motion_executor on a faulty base and faulty odometry (played by the probe), a planner
    that hangs while another writer of cmd_motion lives, the safety input: each window must
    end at once or within a second or two, and the robot not run on."""
    from rclpy.node import Node
    from std_msgs.msg import Bool

    from rfid_interfaces.msg import MotionCommand, MotionResult
    from rfid_ros.qos import liveliness_qos

    exe = Probe('rfid_motion', 'motion_executor',
                ['--ros-args', '--params-file',
                 _config('rfid_motion', 'motion_executor.yaml')], log_dir,
                'motion_executor-faulty-base')
    name = 'motion_executor: executor'
    node = Node('probe_faulty_base', context=w.node.context)
    base = FakeBase(node)
    reader = node.create_publisher(MotionCommand, 'cmd_motion', liveliness_qos(0.5))
    safety = node.create_publisher(Bool, 'safety_stop', 10)
    results: list = []
    node.create_subscription(MotionResult, 'motion_result', results.append, 10)
    w.executor.add_node(node)
    reasons = {getattr(MotionResult, n): n[len('REASON_'):].lower()
               for n in dir(MotionResult) if n.startswith('REASON_')}

    def window(heading: float = 0.0, distance: float = 1.0, during=None,
               publisher=None) -> tuple[str, float, float, float]:
        """Send a MOVE; (reason, elapsed, travelled, turned) of its result."""
        before = len(results)
        start = list(base.pose)
        if publisher is None:
            cmd = MotionCommand(mode=MotionCommand.MOVE, heading=heading, distance=distance,
                                duration=10.0)
            cmd.header.stamp = node.get_clock().now().to_msg()
            reader.publish(cmd)
        if during is not None:
            w.spin(lambda: math.hypot(base.pose[0] - start[0], base.pose[1] - start[1])
                   > 0.05 or abs(base.pose[2] - start[2]) > 0.05, LIMIT)
            during()
        w.spin(lambda: len(results) > before, 15.0)
        moved = math.hypot(base.pose[0] - start[0], base.pose[1] - start[1])
        turned = base.pose[2] - start[2]
        if len(results) == before:
            return 'no result', math.inf, moved, turned
        r = results[-1]
        why = 'done' if r.status == MotionResult.STATUS_DONE else reasons.get(r.reason, '?')
        return why, r.elapsed, moved, turned

    def reset() -> None:
        base.mode, base.offset, base.stamp_age = 'ok', [0.0, 0.0, 0.0], 0.0
        base.second_frame, base.twist = False, None
        w.spin(lambda: False, 1.0)

    try:
        if not w.spin(lambda: name in w.status and reader.get_subscription_count() >= 1):
            report('motion_executor on a probe base starts', 'no diagnostics', False)
            return
        for mode, heading, distance in (('inverted linear', 0.0, 1.0),
                                        ('inverted angular', 1.0, 0.0),
                                        ('stuck', 0.0, 1.0)):
            base.mode = mode
            why, elapsed, moved, turned = window(heading, distance)
            report(f'motion_executor MOVE heading {heading:g} distance {distance:g} on a base '
                   f'{mode}', f'{why} after {elapsed:.2f} s, moved {moved:.2f} m, turned '
                   f'{turned:.2f} rad, level {w.level(name)}',
                   why == 'not_following' and elapsed <= 3.0 and moved < 0.5
                   and abs(turned) < 1.0)
            reset()
        for sent, fault in (('odometry reset 1 m back', lambda: base.offset.__setitem__(0, -1.0)),
                            ('odometry +1 m forward', lambda: base.offset.__setitem__(0, 1.0)),
                            ('odometry yaw +0.5 rad', lambda: base.offset.__setitem__(2, 0.5))):
            why, elapsed, moved, _ = window(0.0, 1.0, during=fault)
            report(f'motion_executor MOVE 1 m, {sent} mid-window', f'{why}, moved {moved:.2f} m',
                   why == 'odom_jump' and moved < 0.6)
            reset()
        base.twist = 1e6
        why, elapsed, moved, turned = window(0.0, 1.0)
        report('motion_executor MOVE 1 m with an odometry twist of 1e6 rad/s',
               f'{why}, moved {moved:.2f} m, turned {turned:.2f} rad', abs(turned) < 0.1)
        reset()
        base.stamp_age = 100.0
        w.spin(lambda: False, 1.0)
        why, _, moved, _ = window(0.0, 1.0)
        report('motion_executor MOVE 1 m on odometry stamped 100 s ago', f'{why}, moved '
               f'{moved:.2f} m', why == 'invalid' and moved < 1e-3)
        reset()
        base.second_frame = True
        x0, y0, yaw0 = base.pose
        why, _, moved, _ = window(0.0, 1.0)
        # Off the line the window began on (its heading then).
        off = abs(-(base.pose[0] - x0) * math.sin(yaw0) + (base.pose[1] - y0) * math.cos(yaw0))
        refused = int(w.counters(name).get('count.wrong_odom_frame', 0))
        report('motion_executor MOVE 1 m on odometry from frames odom and odom_ekf',
               f'{why}, {off:.3f} m off the line, wrong_odom_frame {refused}',
               off < 0.05 and refused > 0)
        reset()
        base.take(True)
        w.spin(lambda: False, 2.0)  # the executor's look at the graph, once a second
        why, _, moved, _ = window(0.0, 0.3)
        report('motion_executor (twist_stamped: auto) MOVE 0.3 m on a TwistStamped-only base',
               f'{why}, moved {moved:.2f} m', why == 'done' and moved > 0.25)
        base.take(None)
        w.spin(lambda: False, 2.0)
        why, elapsed, moved, _ = window(0.0, 1.0)
        report('motion_executor MOVE 1 m with no subscriber on cmd_vel',
               f'{why} after {elapsed:.2f} s, level {w.level(name)}',
               why == 'no_base' and elapsed <= 3.0)
        base.take(False)
        w.spin(lambda: False, 2.0)
        why, _, moved, _ = window(0.0, 2.0, during=lambda: safety.publish(Bool(data=True)))
        report('motion_executor safety_stop true mid-window', f'{why}, moved {moved:.2f} m',
               why == 'safety_stop' and moved < 0.5)
        safety.publish(Bool(data=False))
        reset()
        planner = subprocess.Popen([sys.executable, '-c', HUNG_PLANNER],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        try:
            def hang() -> None:
                planner.send_signal(signal.SIGSTOP)
            why, _, moved, _ = window(publisher=planner, during=hang)
        finally:
            planner.send_signal(signal.SIGCONT)
            planner.kill()
            planner.wait()
        report('motion_executor MOVE 2 m from a planner SIGSTOPped mid-window while another '
               'writer of cmd_motion lives', f'{why}, moved {moved:.2f} m',
               why == 'commander_lost' and moved < 1.0)
    finally:
        w.executor.remove_node(node)
        node.destroy_node()
        code = exe.stop()
        report('motion_executor (probe base) SIGINT after the probes', f'exit {code}',
               code == 0)


def _bag_count(bag: Path, topic: str) -> int | str:
    """Messages of ``topic`` the project's reader finds in ``bag``, or why it cannot read it."""
    from rfid_core.bag import read_messages
    try:
        return len(list(read_messages(bag, [topic])))
    except Exception as err:  # the probe reports what it found
        return f'unreadable ({type(err).__name__}: {str(err)[:60]})'


def _recorder(log_dir: Path, ns: str, output: Path, tag: str, *extra: str,
              wrap: list[str] | None = None) -> Probe:
    args = ['--ros-args', '-r', f'__ns:={ns}', '-p', f'output:={output}', *extra]
    if wrap is None:
        return Probe('rfid_bringup', 'bag_recorder', args, log_dir, tag)
    from rfid_bringup.bringup import resolve_executable
    probe = Probe.__new__(Probe)
    probe.log = log_dir / f'{tag}.log'
    probe.out = open(probe.log, 'wb')
    exe = str(resolve_executable('rfid_bringup', 'bag_recorder'))
    probe.proc = subprocess.Popen([*wrap, exe, *args], stdout=probe.out,
                                  stderr=subprocess.STDOUT)
    return probe


def bag_probes(w: Watcher, log_dir: Path) -> None:
    """bag_recorder under faults: SIGKILL, repeated identical messages on a topic first seen
    without publishers, and a full disk (a 64 KiB tmpfs, where a user namespace can mount
    one)."""
    from geometry_msgs.msg import Twist
    from std_msgs.msg import String

    # Killed: what it had 2 s to write must be readable.
    ns, bag = '/probe_bag_kill', log_dir / 'bag-kill'
    p = _recorder(log_dir, ns, bag, 'bag-kill')
    pub = w.node.create_publisher(String, f'{ns}/chatter', 10)
    try:
        w.spin(lambda: pub.get_subscription_count() > 0)
        for k in range(30):
            pub.publish(String(data=f'm {k}'))
        w.spin(lambda: False, 3.0)
        p.proc.kill()
        p.stop()
        got = _bag_count(bag, f'{ns}/chatter')
        report('bag_recorder: 30 messages, SIGKILL 3 s later', f'bag holds {got}', got == 30)
    finally:
        w.node.destroy_publisher(pub)
        p.stop()

    # /cmd_vel in the demo: a listener first, then a run of identical zero Twists.
    ns, bag = '/probe_bag_same', log_dir / 'bag-same'
    sub = w.node.create_subscription(Twist, f'{ns}/cmd_vel', lambda _: None, 10)
    p = _recorder(log_dir, ns, bag, 'bag-same')
    pub = None
    try:
        w.spin(lambda: w.node.count_subscribers(f'{ns}/cmd_vel') > 1)
        pub = w.node.create_publisher(Twist, f'{ns}/cmd_vel', 10)
        w.spin(lambda: pub.get_subscription_count() > 1)
        for _ in range(40):
            pub.publish(Twist())
            w.spin(lambda: False, 0.02)
        w.spin(lambda: False, 1.5)
        code = p.stop()
        got = _bag_count(bag, f'{ns}/cmd_vel')
        report('bag_recorder: 40 identical Twists on a topic first seen without publishers',
               f'exit {code}, bag holds {got}', got == 40)
    finally:
        if pub is not None:
            w.node.destroy_publisher(pub)
        w.node.destroy_subscription(sub)
        p.stop()

    # A full disk: the recorder in a mount namespace of its own with a 64 KiB tmpfs; its bag
    # is copied out when it ends (the tmpfs goes with the namespace).
    ns, out = '/probe_bag_full', log_dir / 'bag-full'
    small = log_dir / 'tmpfs'
    small.mkdir(exist_ok=True)
    check = subprocess.run(['unshare', '-rm', 'sh', '-c', f'mount -t tmpfs -o size=64k tmpfs '
                            f'{small}'], capture_output=True, timeout=LIMIT)
    if check.returncode != 0:
        report('bag_recorder on a full disk', 'skipped: no user namespace to mount a tmpfs',
               True)
        return
    script = (f'mount -t tmpfs -o size=64k tmpfs {small} || exit 3; "$@" & pid=$!; '
              "trap 'kill -INT $pid' INT TERM; wait $pid; rc=$?; "
              'if [ $rc -gt 128 ]; then wait $pid; rc=$?; fi; '
              f'cp -r {small}/bag {out} 2>/dev/null; exit $rc')
    p = _recorder(log_dir, ns, small / 'bag', 'bag-full', '-p', 'flush_period:=0.3',
                  wrap=['unshare', '-rm', 'sh', '-c', script, 'sh'])
    pub = w.node.create_publisher(String, f'{ns}/chatter', 10)
    name = f'{ns.strip("/")}/bag_recorder: recorder'
    try:
        w.spin(lambda: pub.get_subscription_count() > 0)
        for k in range(60):  # 2 KB at 20 Hz: the tmpfs is full after a few flushes
            pub.publish(String(data=f'{k:04d}' + 'x' * 2000))
            w.spin(lambda: False, 0.05)
        w.spin(lambda: w.level(name) == 2, 5.0)
        level = w.level(name)
        code = p.stop()
        traceback = 'Traceback' in p.text()
        got = _bag_count(out, f'{ns}/chatter')
        report('bag_recorder: 120 KB into a 64 KiB filesystem, then SIGINT',
               f'diagnostics level {level}, exit {code}'
               f'{", traceback" if traceback else ""}, bag holds {got}',
               level == 2 and code == 0 and not traceback and isinstance(got, int) and got > 0)
    finally:
        w.node.destroy_publisher(pub)
        p.stop()


# Hostile robot files: (what, the file's text with TEMPLATE standing for the template's own
# text). Each must end in one line on stderr and exit 2, before any node starts.
HOSTILE_ROBOT_FILES = (
    ('YAML aliases (a billion laughs)',
     'a: &a ["x","x","x","x","x","x","x","x","x"]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\n'
     'c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\nrobot: {odom_topic: [*c,*c,*c,*c,*c,*c]}\n'),
    ('a tab indenting a node section', 'TEMPLATE\nmotion_executor:\n\tros__parameters: {}\n'),
    ('a NUL byte', 'TEMPLATE\n# \0\n'),
    ('a node section without ros__parameters',
     'robot: {dry_run: true}\nmotion_executor: {max_linear_speed: 0.05}\n'),
    ('robot as a list', 'robot: [1, 2]\n'),
    ('odom_topic equal to cmd_vel_topic',
     'robot: {cmd_vel_topic: /cmd_vel, odom_topic: /cmd_vel}\n'),
    ('a negative footprint', 'robot: {footprint_radius: -0.1}\n'),
    ('a parameter without a value', 'rfid_planner:\n  ros__parameters:\n    eps:\n'),
)


def robot_file_probes(log_dir: Path) -> None:
    """Hostile robot files through robot_bringup.py (the path a user takes): one line and
    exit 2 each, no traceback; a quoted all-digit EPC reaches the reader as a string."""
    script = Path(__file__).resolve().parent / 'robot_bringup.py'
    template = Path(_config('rfid_bringup', 'robot.yaml')).read_text()

    def run(text: str, tag: str, *extra: str) -> subprocess.CompletedProcess:
        path = log_dir / f'robot_{tag}.yaml'
        path.write_bytes(text.replace('TEMPLATE', template).encode())
        return subprocess.run([sys.executable, str(script), '--config', str(path), '--print',
                               '--out', str(log_dir / f'robot_{tag}'), *extra],
                              capture_output=True, text=True, timeout=LIMIT)

    for k, (what, text) in enumerate(HOSTILE_ROBOT_FILES):
        run_ = run(text, str(k))
        lines = [ln for ln in run_.stderr.splitlines() if ln.strip()]
        last = lines[-1][:90] if lines else ''
        report(f'robot_bringup --config <{what}>', f'exit {run_.returncode}: {last}',
               run_.returncode == 2 and 'Traceback' not in run_.stderr
               and len(run_.stderr) < 2000)
    run_ = run(template + '\n', 'epc', '--set', "rfid_reader.target_epc='0123456789'")
    params = list((log_dir / 'robot_epc' / 'logs' / 'params').glob('rfid_reader*.yaml'))
    text = params[0].read_text() if params else ''
    report("robot_bringup --set rfid_reader.target_epc='0123456789' --print",
           f'exit {run_.returncode}, params file {"has" if params else "missing"}',
           run_.returncode == 0 and ("'0123456789'" in text or '"0123456789"' in text))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--log-dir', type=Path, default=None, help="keep the nodes' logs here")
    args = ap.parse_args(argv)
    problem = args.log_dir and output_problem(args.log_dir, '--log-dir', make_dirs=True)
    if problem:
        ap.error(problem)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_DOMAIN_ID'] = os.environ.get('HOSTILE_PROBE_DOMAIN_ID', _domain())
    log_dir = args.log_dir or Path(tempfile.mkdtemp(prefix='hostile_probe-'))
    log_dir.mkdir(parents=True, exist_ok=True)
    print(f'ROS_DOMAIN_ID {os.environ["ROS_DOMAIN_ID"]}, loopback only, logs in {log_dir}')
    start_probes(log_dir)
    w = Watcher()
    try:
        base_probes(w, log_dir)
        faulty_base_probes(w, log_dir)
        localizer_probes(w, log_dir)
        planner_probes(w, log_dir)
        bag_probes(w, log_dir)
        robot_file_probes(log_dir)
    finally:
        w.close()
    failed = sum(not ok for _, _, ok in RESULTS)
    print(f'{len(RESULTS) - failed} of {len(RESULTS)} probes passed')
    return 0 if failed == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
