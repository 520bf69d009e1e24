"""The simulated system as data: which executables, with which parameters and remappings.

Both the launch file (for a real Jazzy install) and scripts/bringup.py (which starts the
same installed executables where ros2 launch is not available) build from this one table.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from rfid_core.names import normalize_namespace


@dataclass(frozen=True)
class NodeSpec:
    """One node of the system."""

    package: str
    executable: str
    name: str
    config: str  # file name under share/<package>/config
    parameters: dict[str, object] = field(default_factory=dict)
    remappings: tuple[tuple[str, str], ...] = ()
    namespace: str = ''  # '' (the root) or '/robot1'


def clock_remapping(namespace: str) -> tuple[tuple[str, str], ...]:
    """Remapping of /clock for the nodes of a simulated robot in ``namespace``.

    Each simulated robot has its own wmr_sim, the source of its simulated time; two of them on
    one /clock would make every node's time jump between two clocks. So under a namespace the
    robot's clock is ``<namespace>/clock``, for the simulator that publishes it and for every
    node that reads it (use_sim_time): one remapping, no code. In the root namespace /clock.
    """
    return (('/clock', f'{namespace}/clock'),) if namespace else ()


def sim_system(target_x: float = 1.2, target_y: float = -1.5, alpha: float = 0.5,
               mode: str = 'active', method: str = 'fused', real_time_factor: float = 1.0,
               overrides: dict[str, dict[str, object]] | None = None,
               record: str | None = None, namespace: str = '') -> list[NodeSpec]:
    """The four nodes of the closed loop in simulation, and with ``record`` (a bag
    directory that must not exist yet) a fifth, bag_recorder, that records every topic; the
    bag's metadata holds the tag position and the stop radius the run is judged by.

    ``overrides`` maps a node name (wmr_sim, rfid_reader, rfid_localizer, rfid_planner,
    bag_recorder) to extra parameter values. With ``namespace`` (``robot1`` or ``/robot1``)
    every node runs in it: topics and frame ids follow it, the YAML files still apply (their
    keys are ``/**/<node>``), and the robot has its own clock (:func:`clock_remapping`).
    ValueError if ``namespace`` is not a ROS namespace.
    """
    overrides = overrides or {}
    ns = normalize_namespace(namespace)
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
                               'metadata': f'target_x={float(target_x)!r},'
                                           f'target_y={float(target_y)!r},eps={eps!r}'}))
    return [NodeSpec(s.package, s.executable, s.name, s.config,
                     {**s.parameters, **overrides.get(s.name, {})},
                     s.remappings + clock_remapping(ns), ns)
            for s in specs]


# Start order of the simulated system after the base: each node's listeners exist before the
# node that talks to them, so no window is commanded before the base and a watcher hear it.
# The topics are relative: a watcher in the robot's namespace resolves them into it.
START_ORDER = (('rfid_planner', 'cmd_motion'), ('rfid_localizer', 'rfid/estimate'),
               ('rfid_reader', 'rfid/reads'))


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
