"""Command-line tools check their arguments first: exit 2 with a one-line reason, outputs
checked for writability before the work starts, defaults in the help."""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

import pytest

from rfid_core.cli import finite_problem, output_problem

ROOT = Path(__file__).resolve().parents[1]


def _run(args: list[str], timeout: float = 120.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=ROOT)


def _refused(run: subprocess.CompletedProcess, words: str) -> None:
    assert run.returncode == 2, run.stdout + run.stderr
    assert 'Traceback' not in run.stderr
    assert words in run.stderr.strip().splitlines()[-1], run.stderr


@pytest.fixture
def blocked(tmp_path) -> Path:
    """A path under a file: no one (root neither) can create it."""
    f = tmp_path / 'a_file'
    f.write_text('')
    return f / 'sub' / 'out'


@pytest.mark.parametrize('args, words', [
    (['--random', '-3'], '--random must be >= 1'),
    (['--target', 'nan', '0'], '--target must be finite numbers'),
    (['--target', '1', 'inf'], '--target must be finite numbers'),
    (['--alpha', 'nan'], '--alpha must be finite'),
])
def test_evaluate_refuses_bad_numbers(args, words):
    _refused(_run(['-m', 'rfid_eval.evaluate', *args]), words)


def test_evaluate_checks_the_json_folder_before_the_run(tmp_path):
    # 400 runs would take minutes: refused before the first.
    run = _run(['-m', 'rfid_eval.evaluate', '--random', '400', '--quiet',
                '--json', str(tmp_path / 'missing' / 'x.json')], timeout=60.0)
    _refused(run, 'does not exist')


def test_plot_run_refuses_what_it_cannot_read_or_write(tmp_path, blocked):
    csv = tmp_path / 'run.csv'
    csv.write_text('a,b\n1,2\n')
    _refused(_run(['-m', 'rfid_eval.plot_tool', str(csv)]), 'not a bag')
    _refused(_run(['-m', 'rfid_eval.plot_tool', str(tmp_path)]), 'not a bag')
    _refused(_run(['-m', 'rfid_eval.plot_tool', str(tmp_path / 'none')]), 'does not exist')
    run_json = tmp_path / 'r.json'
    run_json.write_text('{}')
    _refused(_run(['-m', 'rfid_eval.plot_tool', str(run_json), '-o', str(blocked)]),
             'is a file, not a folder')


@pytest.mark.parametrize('module', ['rfid_eval.evaluate', 'rfid_eval.plot_tool'])
def test_help_shows_the_defaults(module):
    run = _run(['-m', module, '--help'])
    assert run.returncode == 0 and '(default:' in run.stdout


def test_bringup_help_shows_the_defaults():
    run = _run([str(ROOT / 'scripts' / 'bringup.py'), '--help'])
    assert run.returncode == 0 and '(default: 20.0)' in run.stdout


def test_output_checks(tmp_path, blocked):
    assert output_problem(tmp_path / 'x.json', '--json') is None
    assert 'does not exist' in output_problem(tmp_path / 'no' / 'x.json', '--json')
    assert 'is a folder' in output_problem(tmp_path, '--json')
    assert output_problem(tmp_path / 'new' / 'deeper' / 'x.png', '-o', make_dirs=True) is None
    assert 'is a file' in output_problem(blocked, '-o', make_dirs=True)
    assert finite_problem([1.0, 2.0], '--target') is None
    assert finite_problem(None, '--target') is None
    assert 'finite' in finite_problem([float('nan')], '--target')


def test_the_views_of_a_run_show_robot_path_estimate_markers_and_plan():
    import json

    import yaml
    config = ROOT / 'rfid_bringup' / 'config'
    layout = json.dumps(json.loads((config / 'foxglove_layout.json').read_text()))
    rviz = json.dumps(yaml.safe_load((config / 'run.rviz').read_text()))
    for text in (layout, rviz):
        for topic in ('/ground_truth/pose', '/odom', '/rfid/markers', '/rfid/plan'):
            assert topic in text, topic
    assert '/rfid/estimate.range_stddev' in layout
