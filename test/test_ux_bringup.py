"""The bringup fails clearly: a node that refuses its parameters is named with its reason at
once (no timeout), and --set overrides of unknown nodes or parameters are refused with the
valid names."""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

import pytest

from rfid_bringup.bringup import exit_reason
from rfid_bringup.system import check_overrides, parameter_names, sim_system
from rfid_ros.testing import wait_until

SCRIPT = Path(__file__).resolve().parents[1] / 'scripts' / 'bringup.py'


def _bringup(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True,
                          text=True, timeout=timeout, env=env)


@pytest.mark.parametrize('args, node, words', [
    (('--alpha', '-0.5'), 'rfid_planner', 'alpha'),
    (('--rtf', '-1'), 'wmr_sim', 'real_time_factor'),
])
def test_a_node_that_refuses_its_parameters_is_named_with_its_reason(tmp_path, args, node,
                                                                      words):
    # --timeout 10000 sim s: were the failure only found by a timeout, the test would time out.
    run = _bringup(*args, '--timeout', '10000', '--out', str(tmp_path / 'out'))
    assert run.returncode == 2, run.stderr
    line = next(ln for ln in run.stderr.splitlines() if ln.startswith(f'bringup: {node} '))
    assert 'exited with status 2' in line and 'invalid parameters' in line and words in line
    assert 'FAILURE: timeout' not in run.stdout


@pytest.mark.parametrize('item, words', [
    ('nonode.foo=1', ["no node 'nonode'", 'wmr_sim, rfid_reader, rfid_localizer']),
    ('rfid_planner.alpah=0.3', ["no parameter 'alpah'", 'did you mean alpha?', 'eps']),
    ('bag_recorder.queue_depth=5', ["no node 'bag_recorder'"]),
])
def test_overrides_of_unknown_nodes_or_parameters_are_refused(tmp_path, item, words):
    run = _bringup('--set', item, '--out', str(tmp_path / 'out'), timeout=60.0)
    assert run.returncode == 2
    assert all(w in run.stderr for w in words), run.stderr
    assert not (tmp_path / 'out').exists()  # refused before anything started


def test_overrides_are_checked_against_each_nodes_declared_parameters():
    specs = sim_system(record='bag')
    check_overrides({'rfid_planner': {'alpha': 0.3, 'use_sim_time': True},
                     'rfid_reader': {'sensor.p_miss': 0.05},
                     'bag_recorder': {'queue_depth': 5}}, specs)
    assert 'alpha' in parameter_names(specs[3])
    with pytest.raises(ValueError, match="rfid_reader has no parameter 'sensor.p_mis'"):
        check_overrides({'rfid_reader': {'sensor.p_mis': 0.05}}, specs)


def test_the_reason_is_read_from_the_nodes_output():
    out = ('[INFO] starting\n'
           'planner_node: invalid parameters: alpha must be in [0, 1], got -0.5\n')
    assert exit_reason(out) == 'planner_node: invalid parameters: alpha must be in [0, 1], ' \
                               'got -0.5'
    tb = 'Traceback (most recent call last):\n  File "x", line 1\nRuntimeError: boom\n'
    assert exit_reason(tb) == 'RuntimeError: boom'
    assert exit_reason('') == 'no output'
    assert exit_reason('last words\n') == 'last words'


def test_a_namespace_taken_by_another_robot_is_refused(context, tmp_path):
    """``robot1/`` is ``robot1``: a second robot there would drive on the first's estimate."""
    from rclpy.node import Node
    other = Node('rfid_planner', namespace='/robot1', context=context)
    try:
        run = _bringup('--namespace', 'robot1/', '--out', str(tmp_path / 'out'), timeout=60.0)
    finally:
        other.destroy_node()
    assert run.returncode == 2, run.stderr
    assert '/robot1/rfid_planner already running' in run.stderr
    assert not list((tmp_path / 'out').glob('logs/*.log'))  # no node started


def test_a_namespace_too_long_is_one_line_and_exit_2(tmp_path):
    run = _bringup('--namespace', 'r' * 250, '--out', str(tmp_path / 'out'), timeout=60.0)
    assert run.returncode == 2 and 'Traceback' not in run.stderr
    assert 'at most 100' in run.stderr.strip().splitlines()[-1]


def test_ctrl_c_stops_the_simulation_without_a_traceback(tmp_path):
    import signal
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = subprocess.Popen([sys.executable, str(SCRIPT), '--out', str(tmp_path / 'out')],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, process_group=0)
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            if line.startswith('Approach in simulation'):
                break
        # Interrupt once nodes are starting (their logs appear), in a bounded wait.
        logs_dir = tmp_path / 'out' / 'logs'
        wait_until(lambda: list(logs_dir.glob('*.log')) or proc.poll() is not None, 60.0)
        os.killpg(proc.pid, signal.SIGINT)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    out = ''.join(lines) + rest
    assert proc.returncode == 130, out
    assert 'Traceback' not in out and 'interrupted' in out, out
    logs = {p.name: p.read_text() for p in (tmp_path / 'out' / 'logs').glob('*.log')}
    assert logs and not any('Traceback' in t for t in logs.values()), logs
