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
