"""Command-line tools check their arguments first: exit 2 with a one-line reason, outputs
checked for writability before the work starts, defaults in the help."""

from __future__ import annotations

import errno
import json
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
    (['--random', '-3'], 'must be an integer in [1, 100000], got -3'),
    (['--random', '1e12'], "not an integer: '1e12'"),
    (['--random', '1000000000000'], 'must be an integer in [1, 100000]'),
    (['--seed', '-5'], 'must be an integer in [0, '),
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
    _refused(_run(['-m', 'rfid_eval.plot_tool', str(run_json), '-o',
                   str(blocked.with_suffix('.png'))]), 'is a file, not a folder')
    # matplotlib would write x.txt as PNG, and /dev/full as /dev/full.png.
    for name in ('x.txt', '/dev/full'):
        _refused(_run(['-m', 'rfid_eval.plot_tool', str(run_json), '-o', name]),
                 'the name must end in .png, .pdf, .svg')


def _disk_full_after(n: int):
    """A write that puts ``n`` characters on the disk, then finds it full."""
    def write(*args, **_kwargs) -> None:
        path = next(a for a in args if isinstance(a, Path))  # Path.write_text's or plot_run's
        with open(path, 'w') as f:
            f.write('{"truncated": ' + 'x' * n)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
    return write


def test_a_full_disk_leaves_no_truncated_file_and_says_so_in_one_line(tmp_path, monkeypatch,
                                                                        capsys):
    from rfid_eval import evaluate, plot_tool
    out = tmp_path / 'runs.json'
    out.write_text('{"old": true}')
    monkeypatch.setattr(Path, 'write_text', _disk_full_after(100))
    assert evaluate.main(['--target', '1.0', '0.0', '--quiet', '--json', str(out)]) == 1
    monkeypatch.undo()
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f'evaluate: cannot write {out}: No space left on device')
    assert out.read_text() == '{"old": true}' and sorted(tmp_path.iterdir()) == [out]
    png = tmp_path / 'run.png'
    monkeypatch.setattr(plot_tool, 'plot_run', _disk_full_after(10))
    doc = {'scenario': {}, 'runs': [{'target': [1.0, 0.0], 'log': [],
                                     'final_pose': [0.0, 0.0, 0.0]}]}
    src = tmp_path / 'r.json'
    src.write_text(json.dumps(doc))
    assert plot_tool.main([str(src), '-o', str(png)]) == 1
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith(
        f'plot_run: cannot write {png}: No space left on device')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['r.json', 'runs.json']


def test_the_summary_keeps_the_paths_as_given():
    from rfid_core.run_record import RunRecord
    from rfid_eval.plot_tool import run_summary
    text = run_summary(RunRecord((1.0, 0.0), 0.3), Path('~/Robots/Run.png'),
                       Path('~/Robots/Bag'))
    assert 'The plot is ~/Robots/Run.png and the bag is ~/Robots/Bag.' in text


@pytest.mark.parametrize('module', ['rfid_eval.evaluate', 'rfid_eval.plot_tool'])
def test_help_shows_the_defaults(module):
    run = _run(['-m', module, '--help'])
    assert run.returncode == 0 and '(default:' in run.stdout


def test_bringup_help_shows_the_defaults():
    run = _run([str(ROOT / 'scripts' / 'bringup.py'), '--help'])
    assert run.returncode == 0 and '(default: 10.0)' in run.stdout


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


# Each script and console tool: one bad argument, refused at once with its reason.
SCRIPT_CASES = [
    ('bench_localization.py', ['--tags', '0'], 'argument --tags: must be an integer'),
    ('bench_montecarlo.py', ['--runs', '-3'], 'argument --runs: must be an integer'),
    ('bench_montecarlo.py', ['--out', 'BLOCKED'], 'is a file, not a folder'),
    ('bench_planner.py', ['--error', 'nan'], 'must be a finite number'),
    ('bench_rssi_learning.py', ['--offset', 'nan'], '--offset must be within +-50 dB'),
    ('bench_serial_scan.py', ['--baud', '0'], 'argument --baud'),
    ('check_under_load.py', ['--rtf', '-1'], 'argument --rtf: must be a number in (0'),
    ('check_under_load.py', ['--set', 'nonode.x=1'], "no node 'nonode'"),
    ('hostile_probe.py', ['--log-dir', 'BLOCKED'], 'is a file, not a folder'),
    ('reproduce_paper.py', ['--max-windows', '0'], 'argument --max-windows'),
    ('show_truth_readers.py', ['--draws', 'x'], "not an integer: 'x'"),
    ('soak_localizer.py', ['--bad-share', '2'], 'must be a share in [0, 1]'),
    ('soak_localizer.py', ['--json', 'BLOCKED'], 'the folder'),
]


@pytest.mark.parametrize('script, args, words', SCRIPT_CASES,
                         ids=[f'{c[0]}:{c[1][0]}' for c in SCRIPT_CASES])
def test_scripts_refuse_a_bad_argument_at_once(script, args, words, blocked):
    args = [str(blocked) if a == 'BLOCKED' else a for a in args]
    _refused(_run([str(ROOT / 'scripts' / script), *args], timeout=60.0), words)


@pytest.mark.parametrize('script', sorted({c[0] for c in SCRIPT_CASES}))
def test_script_help_shows_the_defaults(script):
    run = _run([str(ROOT / 'scripts' / script), '--help'], timeout=60.0)
    assert run.returncode == 0 and '(default:' in run.stdout, run.stderr


def test_calibrate_checks_its_outputs_before_the_fit(tmp_path, blocked):
    rec = tmp_path / 'rec.csv'
    rec.write_text('x,y\n')
    _refused(_run(['-m', 'rfid_localizer.calibration', str(rec), '--out', str(blocked)]),
             'does not exist')
    _refused(_run(['-m', 'rfid_localizer.calibration', str(rec), '--out',
                   str(tmp_path / 'p.yaml'), '--codebook', str(tmp_path / 'no' / 'c.yaml')]),
             'does not exist')
    _refused(_run(['-m', 'rfid_localizer.calibration', str(rec), '--out',
                   str(tmp_path / 'p.yaml'), '--tag', 'nan', '0']), 'must be a finite number')
    run = _run(['-m', 'rfid_localizer.calibration', '--help'])
    assert '(default: 5.0)' in run.stdout


def test_number_types_refuse_with_the_range():
    import argparse

    from rfid_core.cli import positive_float, positive_int, share
    assert positive_int('3') == 3 and positive_float('0.5') == 0.5 and share('1') == 1.0
    for parse, text in ((positive_int, '0'), (positive_int, '1.5'), (positive_float, '0'),
                        (positive_float, 'inf'), (share, '-0.1'), (share, 'nan')):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(text)
