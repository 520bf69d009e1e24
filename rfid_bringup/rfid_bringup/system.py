"""The simulated system as data: which executables, with which parameters and remappings.

Both the launch file (for a real Jazzy install) and scripts/bringup.py (which starts the
same installed executables where ros2 launch is not available) build from this one table.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field


@dataclass(frozen=True)
class NodeSpec:
    """One node of the system."""

    package: str
    executable: str
    name: str
    config: str  # file name under share/<package>/config
    parameters: dict[str, object] = field(default_factory=dict)
    remappings: tuple[tuple[str, str], ...] = ()


# Topics the recorder must be recording (subscribed, matched with their publisher) before
# the reader starts, which begins the loop: then no estimate, command or plan goes unrecorded.
# The reads themselves need only the recorder's subscription (checked by the runner): their
# publisher starts after it.
RECORDED_BEFORE_READS = ('/clock', '/odom', '/ground_truth/pose', '/cmd_motion',
                         '/rfid/estimate', '/rfid/plan', '/rfid/markers', '/diagnostics',
                         '/approach_tag/_action/status', '/approach_tag/_action/feedback')


def sim_system(target_x: float = 1.2, target_y: float = -1.5, alpha: float = 0.5,
               mode: str = 'active', method: str = 'fused', real_time_factor: float = 1.0,
               overrides: dict[str, dict[str, object]] | None = None,
               record: str | None = None) -> list[NodeSpec]:
    """The four nodes of the closed loop in simulation, and with ``record`` (a bag
    directory that must not exist yet) a fifth, bag_recorder, that records every topic; the
    bag's metadata holds the tag position and the stop radius the run is judged by.

    ``overrides`` maps a node name (wmr_sim, rfid_reader, rfid_localizer, rfid_planner,
    bag_recorder) to extra parameter values.
    """
    overrides = overrides or {}
    specs = [
        NodeSpec('wmr_sim', 'wmr_sim_node', 'wmr_sim', 'wmr_sim_node.yaml',
                 {'real_time_factor': real_time_factor}),
        NodeSpec('rfid_reader_driver', 'reader_node', 'rfid_reader', 'reader_node.yaml',
                 {'use_sim_time': True, 'backend': 'sim', 'tag_x': target_x,
                  'tag_y': target_y}),
        NodeSpec('rfid_localizer', 'localizer_node', 'rfid_localizer', 'localizer_node.yaml',
                 {'use_sim_time': True, 'method': method}),
        NodeSpec('rfid_mpc_planner', 'planner_node', 'rfid_planner', 'planner_node.yaml',
                 {'use_sim_time': True, 'mode': mode, 'alpha': alpha}),
    ]
    if record:
        eps = float(overrides.get('rfid_planner', {}).get('eps', 0.30))
        specs.append(NodeSpec('rfid_bringup', 'bag_recorder', 'bag_recorder', 'bag_recorder.yaml',
                              {'use_sim_time': True, 'output': str(record),
                               'expect': list(RECORDED_BEFORE_READS),
                               'metadata': f'target_x={float(target_x)!r},'
                                           f'target_y={float(target_y)!r},eps={eps!r}'}))
    return [NodeSpec(s.package, s.executable, s.name, s.config,
                     {**s.parameters, **overrides.get(s.name, {})}, s.remappings)
            for s in specs]


# Start order of the simulated system after the base: each node's listeners exist before the
# node that talks to them, so no window is commanded before the base and a watcher hear it.
START_ORDER = (('rfid_planner', '/cmd_motion'), ('rfid_localizer', '/rfid/estimate'),
               ('rfid_reader', '/rfid/reads'))


def parameter_value(text: str) -> object:
    """A command-line parameter value as ROS would take it: int, float, bool or string."""
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return {'true': True, 'false': False}.get(text.lower(), text)


def parse_overrides(items: Iterable[str]) -> dict[str, dict[str, object]]:
    """``NODE.PARAM=VALUE`` items as the per-node overrides of :func:`sim_system`;
    ValueError naming the item that is not of that form."""
    overrides: dict[str, dict[str, object]] = {}
    for item in items:
        key, sep, value = item.partition('=')
        node, dot, param = key.partition('.')
        if not (sep and node and dot and param):
            raise ValueError(f'--set wants NODE.PARAM=VALUE, got {item!r}')
        overrides.setdefault(node, {})[param] = parameter_value(value)
    return overrides


# Parameters rclpy declares on every node (an override of them is never unknown).
BUILTIN_PARAMETERS = ('use_sim_time',)


def parameter_names(spec: NodeSpec) -> tuple[str, ...] | None:
    """The parameters ``spec``'s node declares (its module's ``PARAMS``, e.g.
    ``rfid_mpc_planner.planner_node``), or None when the module cannot say; the node itself
    then refuses an unknown name at start."""
    import importlib
    try:
        module = importlib.import_module(f'{spec.package}.{spec.executable}')
        names = tuple(p.name for p in module.PARAMS)
    except Exception:  # not importable here, or no PARAMS table
        return None
    return names + BUILTIN_PARAMETERS


def check_overrides(overrides: dict[str, dict[str, object]], specs: Iterable[NodeSpec],
                    names=parameter_names) -> None:
    """ValueError (one line, with the valid names) for an override of a node that is not in
    ``specs`` or of a parameter its node does not declare."""
    import difflib
    by_name = {s.name: s for s in specs}
    for node, values in overrides.items():
        if node not in by_name:
            raise ValueError(f'--set: no node {node!r} in this system; nodes: '
                             f'{", ".join(by_name)}')
        valid = names(by_name[node])
        if valid is None:
            continue
        for param in values:
            if param not in valid:
                close = difflib.get_close_matches(param, valid, n=1)
                hint = f' (did you mean {close[0]}?)' if close else ''
                raise ValueError(f'--set: {node} has no parameter {param!r}{hint}; its '
                                 f'parameters: {", ".join(sorted(valid))}')
