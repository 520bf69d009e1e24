"""robot_bringup fails clearly: a hostile robot file is one line and exit 2, a node that exits
is named with its reason and its log, Ctrl-C stops every node without a traceback (exit 130),
a planner already running under the same name is refused, and --print is shell-quoted."""

from __future__ import annotations

import os
from pathlib import Path
import shlex
import signal
import subprocess
import sys

from rclpy.node import Node
import yaml

from rfid_ros.testing import wait_until

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / 'scripts' / 'robot_bringup.py'
TEMPLATE = ROOT / 'rfid_bringup' / 'config' / 'robot.yaml'


def _robot_file(tmp_path: Path, **changes: dict) -> Path:
    data = yaml.safe_load(TEMPLATE.read_text())
    # Topics nothing else uses: the runs never meet a base.
    data['robot'].update(cmd_vel_topic='/ux_probe/cmd_vel', odom_topic='/ux_probe/odom')
    for node, params in changes.items():
        data[node]['ros__parameters'].update(params)
    path = tmp_path / 'my robot.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _start(*args: str) -> subprocess.Popen:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.Popen([sys.executable, str(SCRIPT), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env, process_group=0)


def _run(*args: str, timeout: float = 120.0) -> tuple[int, str]:
    proc = _start(*args)
    try:
        out, _ = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, out


def test_ctrl_c_stops_every_node_without_a_traceback(tmp_path):
    out_dir = tmp_path / 'out'
    proc = _start('--config', str(_robot_file(tmp_path)), '--out', str(out_dir))
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            if line.startswith('Approach on the robot'):
                break
        # While the nodes start (some still importing): a terminal's Ctrl-C goes to the
        # runner's process group.
        wait_until(lambda: list((out_dir / 'logs').glob('*.log')) or proc.poll() is not None,
                   60.0)
        os.killpg(proc.pid, signal.SIGINT)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    out = ''.join(lines) + rest
    assert proc.returncode == 130, out
    assert 'Traceback' not in out and 'outcome: interrupted' in out, out
    logs = {p.name: p.read_text() for p in (out_dir / 'logs').glob('*.log')}
    assert logs and not any('Traceback' in t for t in logs.values()), logs


def test_a_node_that_exits_is_named_with_its_reason_and_log(tmp_path):
    code, out = _run('--config', str(_robot_file(tmp_path, rfid_planner={'eps': -1.0})),
                     '--out', str(tmp_path / 'out'))
    assert code == 1, out
    line = next(ln for ln in out.splitlines() if ln.startswith('robot_bringup: rfid_planner'))
    assert 'exited with status 2' in line and 'eps' in line, line
    assert str(tmp_path / 'out' / 'logs' / 'rfid_planner.log') in line


def test_a_hostile_robot_file_is_one_line_and_exit_2(tmp_path):
    path = tmp_path / 'robot.yaml'
    path.write_text('a: &a [x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a]\n'
                    'rfid_reader:\n  ros__parameters:\n    c: [*b, *b, *b, *b, *b, *b]\n')
    code, out = _run('--config', str(path), '--print', timeout=60)
    assert code == 2 and 'Traceback' not in out, out
    assert 'aliases are not allowed' in out.strip().splitlines()[-1]


def test_print_is_shell_quoted(tmp_path):
    config = _robot_file(tmp_path, rfid_reader={'target_epc': '300833'})
    code, out = _run('--config', str(config), '--print', '--out', str(tmp_path / 'o u t'),
                     timeout=60)
    assert code == 0, out
    commands = [shlex.split(line) for line in out.splitlines()]
    assert len(commands) == 4
    reader = next(c for c in commands if c[0].endswith('reader_node'))
    params = Path(reader[[i for i, a in enumerate(reader) if a == '--params-file'][-1] + 1])
    assert ' ' in str(params) and yaml.safe_load(params.read_text())['/rfid_reader'][
        'ros__parameters']['target_epc'] == '300833'


def test_a_planner_already_running_under_the_name_is_refused(context, tmp_path):
    other = Node('rfid_planner', context=context)
    try:
        code, out = _run('--config', str(_robot_file(tmp_path)), '--out',
                         str(tmp_path / 'out'))
    finally:
        other.destroy_node()
    assert code == 2, out
    assert '/rfid_planner already running' in out
    assert not list((tmp_path / 'out' / 'logs').glob('*.log'))  # no node started
