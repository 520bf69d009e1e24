"""Start a system of installed executables the way `ros2 run` finds them (ROS-free).

The executable of ``<package> <executable>`` is ``lib/<package>/<executable>`` under the
package's prefix in the ament index, exactly what ros2run resolves; parameters come from
the package's installed YAML plus per-node overrides, as `ros2 launch` would pass them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import os
from pathlib import Path
import signal
import subprocess
import tempfile
import time

from ament_index_python.packages import get_package_prefix, get_package_share_directory

from rfid_bringup.system import NodeSpec


def resolve_executable(package: str, executable: str) -> Path:
    """``lib/<package>/<executable>`` under the package's prefix; FileNotFoundError if absent."""
    path = Path(get_package_prefix(package)) / 'lib' / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise FileNotFoundError(f'{package} has no executable {executable} (looked for {path})')
    return path


class _Text(str):
    """A string parameter value, written quoted: rcl types a plain scalar by its own rules
    (``0123456789`` would be a number to it, though not to PyYAML)."""


def _typed(value: object) -> object:
    """A parameter value as a params file holds it: strings quoted, a list mixing ints and
    floats a list of floats (ROS arrays have one type)."""
    if isinstance(value, (list, tuple)):
        items = list(value)
        if any(isinstance(v, float) for v in items):
            return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                    for v in items]
        return [_typed(v) for v in items]
    return _Text(value) if isinstance(value, str) else value


def write_params_file(spec: NodeSpec, folder: Path) -> Path:
    """``spec``'s parameters as a ROS params file in ``folder`` (``<name>.params.yaml``),
    keyed by the node's fully qualified name, each value with its YAML type: a quoted
    all-digit EPC stays a string, a value holding ``: `` stays whole (a ``-p name:=value``
    string would be retyped and reparsed by rcl)."""
    import yaml

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f'{spec.name}.params.yaml'
    doc = {f'{spec.namespace}/{spec.name}': {
        'ros__parameters': {k: _typed(v) for k, v in spec.parameters.items()}}}
    # No aliases: rcl's parser does not read them, and a shared list would become one.
    dumper = type('NoAliases', (yaml.SafeDumper,), {'ignore_aliases': lambda *_: True})
    dumper.add_representer(_Text, lambda d, s: d.represent_scalar(
        'tag:yaml.org,2002:str', str(s), style="'"))
    path.write_text(yaml.dump(doc, Dumper=dumper, default_flow_style=False, sort_keys=False,
                              allow_unicode=True), encoding='utf-8')
    return path


def node_command(spec: NodeSpec, params_dir: Path | None = None) -> list[str]:
    """The command line that starts ``spec``: its installed YAML, then its parameters as a
    params file written to ``params_dir`` (a new temporary folder if None), its namespace
    and remappings."""
    config = Path(get_package_share_directory(spec.package)) / 'config' / spec.config
    cmd = [str(resolve_executable(spec.package, spec.executable)), '--ros-args',
           '-r', f'__node:={spec.name}', '--params-file', str(config)]
    if spec.namespace:
        cmd += ['-r', f'__ns:={spec.namespace}']
    if spec.parameters:
        folder = params_dir if params_dir is not None else Path(
            tempfile.mkdtemp(prefix='rfid_params_'))
        cmd += ['--params-file', str(write_params_file(spec, folder))]
    for old, new in spec.remappings:
        cmd += ['-r', f'{old}:={new}']
    return cmd


# Lines of a node's output that say why it refused to start (rfid_ros.main.run_node's).
_REFUSALS = ('invalid parameters', 'invalid arguments')
# Levels of the ROS log lines that say why a node stopped.
_FATAL_LEVELS = ('[FATAL]', '[ERROR]')


def exit_reason(output: str) -> str:
    """Why a node stopped, from its output: its refusal line (run_node prints one for bad
    parameters or arguments), else its last FATAL / ERROR log line, else the last line of a
    traceback, else its last line."""
    lines = [line.strip() for line in output.splitlines() if line.strip()]
    for line in reversed(lines):
        if any(r in line for r in _REFUSALS):
            return line
    for level in _FATAL_LEVELS:
        for line in reversed(lines):
            if line.startswith(level):
                return line
    for k in range(len(lines) - 1, 0, -1):
        if lines[k - 1].startswith('Traceback') or (
                ':' in lines[k] and lines[k].split(':')[0].endswith(('Error', 'Exception'))):
            return lines[k]
    return lines[-1] if lines else 'no output'


# Seconds of discovery before the graph is searched for another robot's planner or
# executor: a DDS participant announces itself every 3 s, and one the newcomer's first
# announcements did not reach is found only at its next one (then its endpoints and nodes).
DISCOVERY_WAIT = 5.0


def already_running(specs: Sequence[NodeSpec], graph: Sequence[tuple[str, str]],
                    names: Sequence[str] = ('rfid_planner', 'motion_executor')) -> list[str]:
    """The fully qualified names of ``specs``' nodes called one of ``names`` that ``graph``
    (the (name, namespace) pairs of ``Node.get_node_names_and_namespaces()``) already has:
    a second planner or executor in one namespace would command the same base."""
    present = {f'{ns.rstrip("/")}/{n}' for n, ns in graph}
    return [f'{s.namespace}/{s.name}' for s in specs
            if s.name in names and f'{s.namespace}/{s.name}' in present]


@dataclass(frozen=True)
class Exit:
    """How a node ended: its exit status and the reason it gave."""

    code: int
    reason: str

    def __str__(self) -> str:
        return f'exited with status {self.code}: {self.reason}'


class System:
    """Processes of a running system; stops them all (SIGTERM, then SIGKILL) on exit.

    The nodes' params files go to ``<log_dir>/params`` (a temporary folder, removed on exit,
    without a log directory)."""

    def __init__(self, specs: Sequence[NodeSpec], log_dir: Path | None = None,
                 env: Mapping[str, str] | None = None) -> None:
        self.specs = list(specs)
        self.log_dir = log_dir
        self.env = dict(os.environ if env is None else env)
        self.procs: dict[str, subprocess.Popen] = {}
        self._log_start: dict[str, int] = {}
        self._tmp = None if log_dir is not None else tempfile.TemporaryDirectory(
            prefix='rfid_params_')
        self.params_dir = log_dir / 'params' if log_dir is not None else Path(self._tmp.name)

    def start(self, name: str | None = None) -> None:
        """Start every node, or only the one called ``name``."""
        for spec in self.specs:
            if name is not None and spec.name != name:
                continue
            out = subprocess.DEVNULL
            if self.log_dir is not None:
                self.log_dir.mkdir(parents=True, exist_ok=True)
                out = open(self.log_dir / f'{spec.name}.log', 'ab')
                # Appended to: this run's output starts here.
                self._log_start[spec.name] = out.tell()
            # A process group of its own: a terminal's Ctrl-C reaches the runner only, which
            # stops the nodes in its order; a node still importing would end in a traceback.
            self.procs[spec.name] = subprocess.Popen(
                node_command(spec, self.params_dir), stdout=out, stderr=subprocess.STDOUT,
                env=self.env, process_group=0)
            if out is not subprocess.DEVNULL:
                out.close()  # the child has its own copy

    def stop(self, name: str | None = None, timeout: float = 10.0,
             last: Sequence[str] = ()) -> dict[str, int]:
        """SIGTERM the nodes (or one), wait up to ``timeout`` s, then SIGKILL; return codes.
        A running node takes SIGTERM as SIGINT (rfid_ros.main.run_node); one still starting
        ends at once, without the traceback a KeyboardInterrupt would print.
        The nodes named in ``last`` are stopped once the others have ended (a recorder then
        keeps what they published up to their end)."""
        names = [n for n in self.procs if name is None or n == name]
        if name is None and last:
            codes = self._stop([n for n in names if n not in last], timeout)
            codes.update(self._stop([n for n in names if n in last], timeout))
            return codes
        return self._stop(names, timeout)

    def _stop(self, names: Sequence[str], timeout: float) -> dict[str, int]:
        for n in names:
            if self.procs[n].poll() is None:
                self.procs[n].send_signal(signal.SIGTERM)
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

    def log(self, name: str) -> Path | None:
        """The file ``name``'s output goes to (None without a log directory)."""
        return None if self.log_dir is None else self.log_dir / f'{name}.log'

    def exited(self) -> dict[str, Exit]:
        """Nodes that are no longer running, each with its status and the reason it gave
        (read from its log)."""
        out = {}
        for name, proc in self.procs.items():
            code = proc.poll()
            if code is None:
                continue
            log = self.log(name)
            text = ''
            try:
                with open(log, 'rb') as f:
                    f.seek(max(self._log_start.get(name, 0), f.seek(0, 2) - 16384))
                    text = f.read().decode(errors='replace')
            except (OSError, TypeError):
                pass
            reason = exit_reason(text) if log else 'no log kept'
            out[name] = Exit(code, reason)
        return out

    def alive(self) -> dict[str, bool]:
        """Which nodes are still running."""
        return {n: p.poll() is None for n, p in self.procs.items()}

    def __enter__(self) -> System:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
        if self._tmp is not None:
            self._tmp.cleanup()
