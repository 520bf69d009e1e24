"""Start a system of installed executables the way `ros2 run` finds them (ROS-free).

The executable of ``<package> <executable>`` is ``lib/<package>/<executable>`` under the
package's prefix in the ament index, exactly what ros2run resolves; parameters come from
the package's installed YAML plus per-node overrides, as `ros2 launch` would pass them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import os
from pathlib import Path
import signal
import subprocess
import time

from ament_index_python.packages import get_package_prefix, get_package_share_directory

from rfid_bringup.system import NodeSpec


def resolve_executable(package: str, executable: str) -> Path:
    """``lib/<package>/<executable>`` under the package's prefix; FileNotFoundError if absent."""
    path = Path(get_package_prefix(package)) / 'lib' / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise FileNotFoundError(f'{package} has no executable {executable} (looked for {path})')
    return path


def _ros_value(value: object) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_ros_value(v) for v in value) + ']'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def node_command(spec: NodeSpec) -> list[str]:
    """The command line that starts ``spec``, with its YAML, overrides, remappings and
    namespace."""
    config = Path(get_package_share_directory(spec.package)) / 'config' / spec.config
    cmd = [str(resolve_executable(spec.package, spec.executable)), '--ros-args',
           '-r', f'__node:={spec.name}', '--params-file', str(config)]
    if spec.namespace:
        cmd += ['-r', f'__ns:={spec.namespace}']
    for key, value in spec.parameters.items():
        cmd += ['-p', f'{key}:={_ros_value(value)}']
    for old, new in spec.remappings:
        cmd += ['-r', f'{old}:={new}']
    return cmd


class System:
    """Processes of a running system; stops them all (SIGINT, then SIGKILL) on exit."""

    def __init__(self, specs: Sequence[NodeSpec], log_dir: Path | None = None,
                 env: Mapping[str, str] | None = None) -> None:
        self.specs = list(specs)
        self.log_dir = log_dir
        self.env = dict(os.environ if env is None else env)
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str | None = None) -> None:
        """Start every node, or only the one called ``name``."""
        for spec in self.specs:
            if name is not None and spec.name != name:
                continue
            out = subprocess.DEVNULL
            if self.log_dir is not None:
                self.log_dir.mkdir(parents=True, exist_ok=True)
                out = open(self.log_dir / f'{spec.name}.log', 'ab')
            self.procs[spec.name] = subprocess.Popen(node_command(spec), stdout=out,
                                                     stderr=subprocess.STDOUT, env=self.env)

    def stop(self, name: str | None = None, timeout: float = 10.0) -> dict[str, int]:
        """SIGINT the nodes (or one), wait up to ``timeout`` s, then SIGKILL; return codes."""
        names = [n for n in self.procs if name is None or n == name]
        for n in names:
            if self.procs[n].poll() is None:
                self.procs[n].send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout
        codes = {}
        for n in names:
            proc = self.procs.pop(n)
            try:
                codes[n] = proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                codes[n] = proc.wait()
        return codes

    def kill(self, name: str) -> None:
        """SIGKILL one node, as a crash would."""
        proc = self.procs.pop(name)
        proc.kill()
        proc.wait()

    def alive(self) -> dict[str, bool]:
        """Which nodes are still running."""
        return {n: p.poll() is None for n, p in self.procs.items()}

    def __enter__(self) -> System:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
