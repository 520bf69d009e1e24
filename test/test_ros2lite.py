"""scripts/ros2lite.py: the `ros2` commands of the robot steps on the PyPI wheels. Its
parsing and message printing without ROS; echo, lifecycle and run against live nodes (each
run a subprocess in this test's ROS domain, with a bounded timeout)."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path
import subprocess
import sys
import threading

from nav_msgs.msg import Odometry
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from rfid_reader_driver.reader_node import ReaderNode
from rfid_ros.testing import private_context, wait_until

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / 'scripts' / 'ros2lite.py'


@pytest.fixture(scope='module')
def lite():
    spec = importlib.util.spec_from_file_location('ros2lite', SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _cli(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=timeout, env=dict(os.environ))


def test_the_arguments_are_the_ros2_ones(lite):
    a = lite.parse_args(['topic', 'echo', '--once', '/odom'])
    assert (a.command, a.verb, a.once, a.topic) == ('topic', 'echo', True, '/odom')
    a = lite.parse_args(['lifecycle', 'set', '/rfid_reader', 'configure'])
    assert (a.node, lite.TRANSITIONS[a.transition]) == ('/rfid_reader', 1)
    a = lite.parse_args(['run', 'rfid_reader_driver', 'reader_node', '--ros-args', '-p',
                         'backend:=serial'])
    assert a.args == ['--ros-args', '-p', 'backend:=serial']
    for bad in (['lifecycle', 'set', '/n', 'explode'], ['topic', 'echo', '--timeout', '0', '/x'],
                ['topic', 'list']):
        with pytest.raises(SystemExit):
            lite.parse_args(bad)


def test_a_message_prints_field_by_field(lite):
    msg = Odometry()
    msg.header.frame_id = 'odom'
    msg.pose.pose.position.x = 0.5
    text = lite.to_text(msg)
    assert "frame_id: 'odom'" in text
    assert '\n  pose:\n    position:\n      x: 0.5' in text
    assert 'covariance: [0.0, 0.0' in text
    assert lite.message_class('nav_msgs/msg/Odometry') is Odometry
    for bad in ('Odometry', 'nav_msgs/Odometry', 'nav_msgs/foo/Odometry'):
        with pytest.raises(ValueError):
            lite.message_class(bad)


@pytest.fixture
def live_reader():
    """A simulated reader (a managed node) and an odometry publisher, spun in a thread."""
    ns = f'/lite_test_{os.getpid()}'
    with private_context() as ctx:
        reader = ReaderNode(namespace=ns, context=ctx, parameter_overrides=[
            Parameter('scan_when_still', value=False)])
        pub = reader.create_publisher(Odometry, 'odom', 10)

        def odom() -> None:
            msg = Odometry()
            msg.pose.pose.position.x = 0.25
            pub.publish(msg)
        reader.create_timer(0.1, odom)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(reader)
        thread = threading.Thread(target=executor.spin, daemon=True)
        thread.start()
        try:
            yield reader, ns
        finally:
            executor.shutdown()
            thread.join(10.0)
            reader.destroy_node()


def test_echo_once_lifecycle_get_and_set_against_live_nodes(live_reader):
    reader, ns = live_reader
    echo = _cli('topic', 'echo', '--once', '--timeout', '30', f'{ns}/odom')
    assert echo.returncode == 0, echo.stderr
    assert 'x: 0.25' in echo.stdout and echo.stdout.count('---') == 1
    got = _cli('lifecycle', 'get', f'{ns}/rfid_reader')
    assert got.returncode == 0 and got.stdout.startswith('active'), got
    assert _cli('lifecycle', 'set', f'{ns}/rfid_reader', 'deactivate').returncode == 0
    assert wait_until(lambda: reader.lifecycle_state == 'inactive', 10.0)
    refused = _cli('lifecycle', 'set', f'{ns}/rfid_reader', 'deactivate')
    assert refused.returncode == 1 and 'failed' in refused.stdout


def test_echo_of_a_silent_topic_and_run_of_a_missing_executable_fail_clearly():
    silent = _cli('topic', 'echo', '--once', '--timeout', '1', f'/nothing_{os.getpid()}')
    assert silent.returncode == 3 and 'no publisher' in silent.stderr
    missing = _cli('run', 'rfid_reader_driver', 'no_such_node')
    assert missing.returncode == 1 and 'no executable no_such_node' in missing.stderr
