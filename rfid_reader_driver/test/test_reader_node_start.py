"""reader_node started as a process: bad settings stop it with a reason, and a serial port
that can never work is said on the console at once, not only on /diagnostics."""

from __future__ import annotations

import os
from pathlib import Path
import select
import signal
import subprocess
import sys
import time

import pytest

READER = [sys.executable, '-m', 'rfid_reader_driver.reader_node', '--ros-args']


def _env() -> dict[str, str]:
    # A domain of its own per process: the node must not meet the other tests' nodes.
    return {**os.environ, 'ROS_DOMAIN_ID': str(100 + os.getpid() % 100)}


@pytest.mark.parametrize('epc, reason', [("''", 'tag_epc must not be empty'),
                                         ('zz', 'tag_epc: EPC must be hex')])
def test_a_bad_simulated_tag_epc_stops_the_node_with_a_reason(epc, reason):
    proc = subprocess.run(READER + ['-p', f'tag_epc:={epc}'], capture_output=True, text=True,
                          timeout=60, env=_env())
    assert proc.returncode == 2, proc.stderr
    assert 'invalid parameters' in proc.stderr and reason in proc.stderr


def _first_error_line(proc: subprocess.Popen, deadline: float) -> str:
    """The first console line at level ERROR, waiting at most until ``deadline``."""
    buffered = b''
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], 0.2)
        if not ready:
            if proc.poll() is not None:
                break
            continue
        chunk = os.read(proc.stderr.fileno(), 4096)
        if not chunk:
            break
        buffered += chunk
        for line in buffered.decode(errors='replace').splitlines():
            if '[ERROR]' in line:
                return line
    return ''


@pytest.mark.parametrize('port', ['bogus://x', '/dev/null', 'regular_file'])
def test_a_port_that_can_never_work_is_said_on_the_console(port, tmp_path: Path):
    if port == 'regular_file':
        port = str(tmp_path / 'not_a_tty')
        Path(port).write_text('hello')
    proc = subprocess.Popen(READER + ['-p', 'backend:=serial', '-p', f'serial.port:={port}'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=_env())
    try:
        line = _first_error_line(proc, time.monotonic() + 30.0)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    assert line, 'no error on the console'
    assert 'reader not connected' in line and port in line
    assert proc.returncode == 0


def test_a_bad_port_is_said_on_the_console_at_once_then_throttled(capfd, tmp_path: Path):
    """Autostart's first configure runs in the constructor: the error is on the console
    before the node has spun once; the retries every AUTOSTART_RETRY s repeat it at most
    every ALARM_THROTTLE s (the count of attempts is on /diagnostics)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from rfid_reader_driver.reader_node import ALARM_THROTTLE, AUTOSTART_RETRY, ReaderNode
    from rfid_ros.testing import private_context, spin_until

    port = str(tmp_path / 'ttyUSB9')
    with private_context() as ctx:
        node = ReaderNode(context=ctx, namespace=f'/start_{os.getpid()}', parameter_overrides=[
            Parameter('backend', value='serial'), Parameter('serial.port', value=port)])
        try:
            errors = [line for line in capfd.readouterr().err.splitlines() if '[ERROR]' in line]
            assert len(errors) == 1, errors
            assert 'configure failed: reader not connected' in errors[0] and port in errors[0]
            failures = node.health.counters
            assert failures['configure_failures'] == 1
            # Attempts within one throttle period: no new line.
            within = int(ALARM_THROTTLE // AUTOSTART_RETRY)
            executor = SingleThreadedExecutor(context=ctx)
            executor.add_node(node)
            assert spin_until(executor, lambda: failures['configure_failures'] >= within,
                              ALARM_THROTTLE + 10.0)
            err = capfd.readouterr().err
            assert '[ERROR]' not in err, err
            # Past the throttle period: said again.
            assert spin_until(executor, lambda: '[ERROR]' in capfd.readouterr().err,
                              2 * ALARM_THROTTLE + 10.0), 'the error was not repeated'
            assert failures['configure_failures'] > within
            executor.shutdown()
        finally:
            node.destroy_node()
