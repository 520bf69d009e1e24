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
