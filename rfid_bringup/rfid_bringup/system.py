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


def sim_system(target_x: float = 1.2, target_y: float = -1.5, alpha: float = 0.5,
               mode: str = 'active', method: str = 'fused', real_time_factor: float = 1.0,
               overrides: dict[str, dict[str, object]] | None = None,
               record: str | None = None) -> list[NodeSpec]:
    """The nodes of the closed loop in simulation: base, reader, localizer, planner and the
    motion executor (planner -> ``cmd_motion`` -> motion_executor -> ``cmd_vel`` -> base,
    the chain of a real robot), and with ``record`` (a bag
    directory that must not exist yet) a fifth, bag_recorder, that records every topic; the
    bag's metadata holds the tag position and the stop radius the run is judged by.

    ``overrides`` maps a node name (wmr_sim, rfid_reader, rfid_localizer, rfid_planner,
    motion_executor, bag_recorder) to extra parameter values.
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
        # Delivery delays are wall-clock: at a real-time factor k a command may be k times
        # as old on the simulated clock its stamp is on, and takes k times as long to act.
        NodeSpec('rfid_motion', 'motion_executor', 'motion_executor', 'motion_executor.yaml',
                 {'use_sim_time': True, 'max_command_age': 1.0 * float(real_time_factor),
                  'response_delay': min(2.0, 0.01 * float(real_time_factor))}),
    ]
    if record:
        eps = float(overrides.get('rfid_planner', {}).get('eps', 0.30))
        specs.append(NodeSpec('rfid_bringup', 'bag_recorder', 'bag_recorder', 'bag_recorder.yaml',
                              {'use_sim_time': True, 'output': str(record),
                               'metadata': f'target_x={float(target_x)!r},'
                                           f'target_y={float(target_y)!r},eps={eps!r}'}))
    return [NodeSpec(s.package, s.executable, s.name, s.config,
                     {**s.parameters, **overrides.get(s.name, {})}, s.remappings)
            for s in specs]


# Start order of the simulated system after the base: each node's listeners exist before the
# node that talks to them, so no window is commanded before the base and a watcher hear it.
START_ORDER = (('motion_executor', '/cmd_vel'), ('rfid_planner', '/cmd_motion'),
               ('rfid_localizer', '/rfid/estimate'), ('rfid_reader', '/rfid/reads'))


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
