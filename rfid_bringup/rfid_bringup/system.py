"""The simulated system as data: which executables, with which parameters and remappings.

Both the launch file (for a real Jazzy install) and scripts/bringup.py (which starts the
same installed executables where ros2 launch is not available) build from this one table.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
import re

from rfid_core.geometry import ROBOT_FILE_KEYS, robot_geometry, RobotGeometry
from rfid_core.names import normalize_namespace
from rfid_localizer.estimators import DEFAULT_METHOD
from rfid_motion.executor_core import on_simulated_clock


def _simulated_executor(real_time_factor: float) -> dict[str, float]:
    """The executor's overrides beside a simulator at ``real_time_factor``: its allowances
    for wall-clock delays (:func:`on_simulated_clock`) and 10 ms of wall clock's response
    delay, on the simulated clock."""
    return {**on_simulated_clock(real_time_factor),
            'response_delay': min(2.0, 0.01 * float(real_time_factor))}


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


# Topics the recorder must be recording (subscribed, matched with their publisher) before
# the reader starts, which begins the loop: then no estimate, command or plan goes unrecorded.
# The reads themselves need only the recorder's subscription (checked by the runner): their
# publisher starts after it.
RECORDED_BEFORE_READS = ('/clock', '/odom', '/ground_truth/pose', '/cmd_motion',
                         '/rfid/estimate', '/rfid/plan', '/rfid/markers', '/diagnostics',
                         '/approach_tag/_action/status', '/approach_tag/_action/feedback')


def sim_system(target_x: float = 1.2, target_y: float = -1.5, alpha: float | None = None,
               mode: str | None = None, method: str = DEFAULT_METHOD,
               real_time_factor: float = 1.0,
               overrides: dict[str, dict[str, object]] | None = None,
               record: str | None = None, reader: str = 'default',
               namespace: str = '') -> list[NodeSpec]:
    """The nodes of the closed loop in simulation: base, reader, localizer, planner and the
    motion executor (planner -> ``cmd_motion`` -> motion_executor -> ``cmd_vel`` -> base,
    the chain of a real robot), and with ``record`` (a bag
    directory that must not exist yet) a fifth, bag_recorder, that records every topic; the
    bag's metadata holds the tag position and the stop radius the run is judged by.

    ``alpha`` and ``mode`` set the planner's (None: its own, from its YAML).
    ``overrides`` maps a node name (wmr_sim, rfid_reader, rfid_localizer, rfid_planner,
    motion_executor, bag_recorder) to extra parameter values. ``reader`` is a preset of
    :mod:`rfid_core.readers`: the simulated reader and the localizer use it
    (``sensor.reader``, the planner too: its probe edges are the read ranges); the default
    reader leaves the nodes' parameters as their YAML has them. With ``namespace``
    (``robot1`` or ``/robot1``) every node runs in it: topics and frame ids follow it, the
    YAML files still apply (their keys are ``/**/<node>``), and the robot has its own clock
    (:func:`clock_remapping`). ValueError if ``namespace`` is not a ROS namespace.
    """
    from rfid_core.readers import DEFAULT, reader_model
    overrides = overrides or {}
    reader_model(reader)  # ValueError for an unknown preset
    sensor = {} if reader == DEFAULT else {'sensor.reader': reader}
    ns = normalize_namespace(namespace)
    specs = [
        NodeSpec('wmr_sim', 'wmr_sim_node', 'wmr_sim', 'wmr_sim_node.yaml',
                 {'real_time_factor': real_time_factor}),
        NodeSpec('rfid_reader_driver', 'reader_node', 'rfid_reader', 'reader_node.yaml',
                 {'use_sim_time': True, 'backend': 'sim', 'tag_x': target_x,
                  'tag_y': target_y, **sensor}),
        NodeSpec('rfid_localizer', 'localizer_node', 'rfid_localizer', 'localizer_node.yaml',
                 {'use_sim_time': True, 'method': method, **sensor}),
        NodeSpec('rfid_mpc_planner', 'planner_node', 'rfid_planner', 'planner_node.yaml',
                 {'use_sim_time': True, **({} if mode is None else {'mode': mode}),
                  **({} if alpha is None else {'alpha': alpha}), **sensor}),
        NodeSpec('rfid_motion', 'motion_executor', 'motion_executor', 'motion_executor.yaml',
                 {'use_sim_time': True, **_simulated_executor(real_time_factor)}),
    ]
    if record:
        eps = float(overrides.get('rfid_planner', {}).get('eps', planner_default('eps')))
        specs.append(NodeSpec('rfid_bringup', 'bag_recorder', 'bag_recorder', 'bag_recorder.yaml',
                              {'use_sim_time': True, 'output': str(record),
                               'expect': list(RECORDED_BEFORE_READS),
                               'metadata': f'target_x={float(target_x)!r},'
                                           f'target_y={float(target_y)!r},eps={eps!r}'}))
    return check_system(couple_base_pointing([
        NodeSpec(s.package, s.executable, s.name, s.config,
                 {**s.parameters, **overrides.get(s.name, {})},
                 s.remappings + clock_remapping(ns), ns)
        for s in specs]))


def _declared_default(module: str, name: str) -> object:
    """The default a node declares for parameter ``name`` (its module's ``PARAMS``, which its
    YAML holds)."""
    import importlib
    return next(p.default for p in importlib.import_module(module).PARAMS if p.name == name)


def planner_default(name: str) -> object:
    """The planner's default of parameter ``name``."""
    return _declared_default('rfid_mpc_planner.planner_node', name)


def planner_value(specs: Iterable[NodeSpec], name: str) -> object:
    """What the planner of ``specs`` runs with for ``name``: the value its spec sets (the
    options and overrides, merged), else its default."""
    planner = next(s for s in specs if s.name == 'rfid_planner')
    return planner.parameters.get(name, planner_default(name))


def _reader_default(name: str) -> object:
    return _declared_default('rfid_reader_driver.reader_node', name)


def base_pointed_scan_time(reader: dict[str, object]) -> float:
    """The longest a base-pointed scan normally takes (s): a turn to each of the plan's three
    angles and back, each within its window, the reads of ``sensor.levels`` levels (the
    default plan's when not given) and the pause after it."""
    from rfid_core.sensor_model import DEFAULT_LEVELS, range_table_for_levels
    levels = reader.get('sensor.levels') or DEFAULT_LEVELS
    plan = range_table_for_levels(int(levels)).plan

    def value(name: str) -> float:
        return float(reader.get(name, _reader_default(name)))
    return ((plan.n_angles + 1) * value('base_turn_duration')
            + plan.n_reads * value('read_period') + value('base_scan_pause'))


def couple_base_pointing(specs: list[NodeSpec]) -> list[NodeSpec]:
    """``specs`` fitted to a reader that turns the robot during its scans (``pointing:
    base``), unless a node's own section says otherwise: the localizer is told so and by how
    much the reader may leave the robot off (the reader's ``pan_tolerance``), and the
    planner waits for an estimate for a window plus such a scan (``estimate_timeout``:
    the default, a window plus a scan of a fixed antenna, would hold every window)."""
    reader = next((s for s in specs if s.name == 'rfid_reader'), None)
    if reader is None or reader.parameters.get('pointing') != 'base':
        return specs
    values = reader.parameters
    tolerance = float(values.get('pan_tolerance', _reader_default('pan_tolerance')))
    coupled = {'rfid_localizer': {'base_pointing': True, 'base_pointing_tolerance': tolerance}}
    planner = next((s for s in specs if s.name == 'rfid_planner'), None)
    if planner is not None:
        from rfid_mpc_planner.planner_node import PARAMS as PLANNER_PARAMS
        window = float(planner.parameters.get(
            'window', next(p.default for p in PLANNER_PARAMS if p.name == 'window')))
        coupled['rfid_planner'] = {
            'estimate_timeout': round(window + base_pointed_scan_time(values) + 5.0, 1)}
    return [NodeSpec(s.package, s.executable, s.name, s.config,
                     {**coupled.get(s.name, {}), **s.parameters}, s.remappings, s.namespace)
            for s in specs]


def node_values(spec: NodeSpec) -> dict[str, object] | None:
    """The parameter values ``spec``'s node starts with: its declared defaults (which its
    installed YAML holds) under the spec's own; None when its module cannot say."""
    import importlib
    try:
        params = importlib.import_module(f'{spec.package}.{spec.executable}').PARAMS
    except Exception:  # not importable here, or no PARAMS table
        return None
    return {**{p.name: p.default for p in params}, **spec.parameters}


def system_problems(specs: Iterable[NodeSpec]) -> list[str]:
    """What the nodes of ``specs`` would disagree on, each node's values being fine alone:
    the planner's speed and window against what the executor accepts, and one scan plan
    (``sensor.*`` levels and angles) for the reader, the localizer and the planner."""
    values = {s.executable: v for s in specs if (v := node_values(s)) is not None}
    out = []
    planner, executor = values.get('planner_node'), values.get('motion_executor')
    if planner is not None and executor is not None:
        if float(planner['max_speed']) > float(executor['max_linear_speed']):
            out.append(f'the planner plans at max_speed {planner["max_speed"]} m/s, the '
                       f'executor drives at most max_linear_speed '
                       f'{executor["max_linear_speed"]} m/s: its windows could not end in '
                       'their duration')
        if float(planner['window']) > float(executor['max_window']):
            out.append(f'the planner\'s window ({planner["window"]} s) is longer than the '
                       f'executor\'s max_window ({executor["max_window"]} s): it would refuse '
                       'every MOVE')
    out.extend(_sensing_problems(values))
    return out


def _sensing_problems(values: dict[str, dict[str, object]]) -> list[str]:
    # One scan plan for the three: the reader sends it, the localizer decodes it, the
    # planner probes its levels. The read ranges beyond it may differ: the simulated reader's
    # are its truth, and the localizer may carry a belief of its own (docs/belief.md, "On a
    # robot": the link-budget belief there, the nominal table in the planner's probe edges).
    from rfid_ros.sensor_params import sensor_model_from
    models = {}
    for node in ('reader_node', 'localizer_node', 'planner_node'):
        if node in values:
            try:
                models[node] = sensor_model_from(values[node])
            except (KeyError, ValueError):
                return []  # the node refuses its own values, with its reason, at start
    out = []
    plans = {n: (tuple(m.plan.intensities_db), tuple(m.plan.angles)) for n, m in models.items()}
    if len(set(plans.values())) > 1:
        out.append('the scan plans differ (' + ', '.join(
            f'{n}: {len(p[0])} levels {list(p[0])} dB at {len(p[1])} angles'
            for n, p in plans.items()) + '): set the same sensor.* for the reader, the '
            'localizer and the planner')
    return out


def check_system(specs: list[NodeSpec]) -> list[NodeSpec]:
    """``specs``, or ValueError with every rule across nodes they break
    (:func:`system_problems`)."""
    problems = system_problems(specs)
    if problems:
        raise ValueError('the nodes disagree: ' + '; '.join(problems))
    return specs


# Start order of the simulated system after the base: each node's listeners exist before the
# node that talks to them, so no window is commanded before the base and a watcher hear it.
# The topics are relative: a watcher in the robot's namespace resolves them into it.
START_ORDER = (('motion_executor', 'cmd_vel'), ('rfid_planner', 'cmd_motion'),
               ('rfid_localizer', 'rfid/estimate'), ('rfid_reader', 'rfid/reads'))


def parameter_value(text: str) -> object:
    """A command-line parameter value as ROS would take it: int, float, bool or string; a
    value in quotes (``'0123'``) is the string inside them."""
    if len(text) >= 2 and text[0] == text[-1] and text[0] in '\'"':
        return text[1:-1]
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


# --- the hardware profile ---------------------------------------------------------------------

# The executor of the planner's windows on a real base (package rfid_motion): MotionCommand
# on cmd_motion in, geometry_msgs Twist / TwistStamped on cmd_vel out, closed loop on odom.
# With its parameter ``dry_run`` it plans and logs but publishes no motion.
MOTION_EXECUTOR = ('rfid_motion', 'motion_executor')
# Nodes of the hardware profile, and the keys of the robot file besides theirs.
HARDWARE_NODES = ('rfid_reader', 'rfid_localizer', 'rfid_planner', 'motion_executor')
ROBOT_DEFAULTS = {'cmd_vel_topic': '/cmd_vel', 'odom_topic': '/odom', 'dry_run': True,
                  'calibration_file': '', **ROBOT_FILE_KEYS}
# Start order on a robot: the executor (it owns the base and stands still without a
# command), then the planner, the localizer, and the reader last (its reads begin the loop).
HARDWARE_START_ORDER = ('motion_executor', 'rfid_planner', 'rfid_localizer', 'rfid_reader')
# ``dry_run: turns``: the reader may turn the robot in place (base pointing), the planner's
# windows are never executed: the planner commands this topic instead of cmd_motion.
DRY_RUN_TURNS = 'turns'
PLANNED_MOTION = 'planned_motion'


# A robot file is a few kilobytes; a bound keeps a hostile one from exhausting memory.
MAX_ROBOT_FILE_BYTES = 1 << 20
_TOPIC_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


def _read_robot_yaml(path: str) -> object:
    """The robot file's YAML document; ValueError (one line) for a file too large, not UTF-8,
    with a NUL, with YAML aliases (a few bytes of them expand to gigabytes) or not YAML."""
    import yaml

    with open(path, 'rb') as f:
        raw = f.read(MAX_ROBOT_FILE_BYTES + 1)
    if len(raw) > MAX_ROBOT_FILE_BYTES:
        raise ValueError(f'{path}: larger than {MAX_ROBOT_FILE_BYTES} bytes: not a robot file')
    if b'\0' in raw:
        line = raw[:raw.index(b'\0')].count(b'\n') + 1
        raise ValueError(f'{path}: line {line}: a NUL byte: not a text file')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as err:
        raise ValueError(f'{path}: not UTF-8 text (byte {err.start})') from None
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                raise ValueError(f'{path}: line {event.start_mark.line + 1}: YAML alias '
                                 f'*{event.anchor}: aliases are not allowed in a robot file '
                                 '(write each value out)')
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        where = f'line {mark.line + 1}, column {mark.column + 1}: ' if mark else ''
        what = getattr(err, 'problem', None) or str(err).splitlines()[0]
        hint = ' (YAML indents with spaces, never tabs)' if '\t' in text else ''
        raise ValueError(f'{path}: {where}not valid YAML: {what}{hint}') from None


def _flat(section: dict, prefix: str = '') -> dict[str, object]:
    """Nested parameter maps as ROS names them: ``{serial: {port: x}}`` -> ``serial.port``."""
    out: dict[str, object] = {}
    for key, value in section.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_flat(value, f'{name}.'))
        else:
            out[name] = value
    return out


def parameter_problem(name: str, value: object) -> str | None:
    """Why ``value`` cannot be a ROS parameter value (bool, int, float, string, or a list of
    one of them; ints among floats are floats), or None."""
    scalars = (bool, int, float, str)
    if value is None:
        return f"{name} has no value (write '' for an empty string)"
    if isinstance(value, scalars):
        return None
    if isinstance(value, list):
        kinds = {type(v) for v in value}
        if len(kinds) <= 1 and kinds <= set(scalars) or kinds == {int, float}:
            return None
        return f'{name} must be a list of values of one type, got {value!r}'[:200]
    return f'{name} must be a number, a string, true/false or a list, got {value!r}'[:200]


def topic_problem(key: str, topic: object) -> str | None:
    """Why ``topic`` (the robot file's ``robot.<key>``) is not a ROS topic name, or None."""
    if not isinstance(topic, str) or not topic.strip('/ '):
        return f'robot.{key} must be a topic name, got {topic!r}'
    tokens = topic.removeprefix('~').removeprefix('/').split('/')
    if len(topic) > 255 or not all(_TOPIC_TOKEN.fullmatch(t) for t in tokens):
        return (f'robot.{key}: {topic[:80]!r} is not a ROS topic name (tokens of letters, '
                'digits and underscores, not starting with a digit, joined by /)')
    return None


def load_robot_config(path: str) -> dict[str, object]:
    """The robot file (rfid_bringup/config/robot.yaml as the template): ``robot`` settings
    and each node's ``ros__parameters`` (flattened to ROS names, each a typed value);
    ValueError naming what is wrong.

    A node section must hold ``ros__parameters:`` and nothing else: that is the ROS params
    file shape the template documents and ``--params-file`` reads, so a section of another
    shape (the parameters directly under the node) is refused, not silently ignored.
    """
    data = _read_robot_yaml(path)
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ValueError(f'{path}: not a mapping of sections')
    unknown = sorted(set(data) - {'robot', *HARDWARE_NODES}, key=str)
    if unknown:
        raise ValueError(f'{path}: unknown section(s) {", ".join(map(str, unknown))}; valid: '
                         f'robot, {", ".join(HARDWARE_NODES)}')
    robot = data.get('robot')
    robot = {} if robot is None else robot
    if not isinstance(robot, dict):
        raise ValueError(f'{path}: the robot section must be a mapping of settings '
                         f'({", ".join(ROBOT_DEFAULTS)}), got {robot!r}'[:300])
    bad = sorted(set(robot) - set(ROBOT_DEFAULTS), key=str)
    if bad:
        raise ValueError(f'{path}: unknown robot setting(s) {", ".join(map(str, bad))}; valid: '
                         f'{", ".join(ROBOT_DEFAULTS)}')
    robot = {**ROBOT_DEFAULTS, **robot}
    nodes: dict[str, dict[str, object]] = {}
    for name in HARDWARE_NODES:
        section = data.get(name)
        section = {} if section is None else section
        shape = f'{path}: {name} must hold ros__parameters: {{name: value}}'
        if not isinstance(section, dict):
            raise ValueError(shape)
        others = sorted(set(section) - {'ros__parameters'}, key=str)
        if others:
            raise ValueError(f'{shape}; found {", ".join(map(str, others))} directly under '
                             f'{name} (indent it under ros__parameters:)'[:300])
        params = section.get('ros__parameters')
        params = {} if params is None else params
        if not isinstance(params, dict):
            raise ValueError(shape)
        if not all(isinstance(k, str) for k in params):
            raise ValueError(f'{shape}; the names must be strings')
        params = _flat(params)
        for key, value in params.items():
            problem = parameter_problem(key, value)
            if problem:
                raise ValueError(f'{path}: {name}: {problem}')
        nodes[name] = params
    for key in ('cmd_vel_topic', 'odom_topic'):
        problem = topic_problem(key, robot[key])
        if problem:
            raise ValueError(f'{path}: {problem}')
    if robot['cmd_vel_topic'].strip('/') == robot['odom_topic'].strip('/'):
        raise ValueError(f'{path}: robot.cmd_vel_topic and robot.odom_topic are both '
                         f'{robot["odom_topic"]!r}: the base\'s velocity input and its '
                         'odometry are two topics')
    if not isinstance(robot['dry_run'], bool) and robot['dry_run'] != DRY_RUN_TURNS:
        raise ValueError(f'{path}: robot.dry_run must be true, false or {DRY_RUN_TURNS}, got '
                         f'{robot["dry_run"]!r}')
    try:
        geometry = robot_geometry(robot)
    except ValueError as err:
        raise ValueError(f'{path}: robot.{err}') from None
    for node, params in geometry_parameters(geometry).items():
        twice = sorted(set(params) & set(nodes[node]))
        if twice:
            raise ValueError(f'{path}: {node} sets {", ".join(twice)}: the robot section '
                             'holds the geometry (footprint_radius, antenna_x, antenna_y, '
                             'antenna_yaw), once for every node')
    return {'robot': robot, 'nodes': nodes, 'geometry': geometry}


# What a calibration gives that a node section may still set: how far the localizer may learn
# the RSSI offset away from the calibrated one is a choice, not a measurement.
CALIBRATION_TUNING = ('fusion.rssi_offset_sigma_db',)


def calibration_parameters(value: object, robot_file: str,
                           nodes: dict[str, dict[str, object]]) -> dict[str, dict[str, object]]:
    """The robot file's ``robot.calibration_file`` (a guided calibration,
    :mod:`rfid_core.guided_calibration`; a relative path is the robot file's directory's) as
    the parameters of the nodes that take it: the reader's, the localizer's and the planner's
    ``sensor.*`` and the localizer's RSSI offset and ceiling. Empty: none. ValueError (one
    line) for a file that is not a calibration, and for a node section that sets what it sets
    (one source for each value)."""
    from pathlib import Path

    from rfid_core import guided_calibration
    if not isinstance(value, str):
        raise ValueError(f'{robot_file}: robot.calibration_file must be a path, got {value!r}')
    if not value:
        return {}
    cal = Path(value).expanduser()
    if not cal.is_absolute():
        cal = Path(robot_file).resolve().parent / cal
    try:
        params = guided_calibration.node_parameters(guided_calibration.load_calibration(cal))
    except ValueError as err:
        raise ValueError(f'{robot_file}: robot.calibration_file: {err}') from None
    for node, values in params.items():
        for key in CALIBRATION_TUNING:  # the section's choice, when it makes one
            if key in nodes.get(node, {}):
                values.pop(key, None)
        taken = set(values) | ({'calibration_file'} if node == 'rfid_localizer' else set())
        twice = sorted(k for k in nodes.get(node, {}) if k in taken or k.startswith('sensor.'))
        if twice:
            raise ValueError(f'{robot_file}: {node} sets {", ".join(twice)}: robot.'
                             'calibration_file gives the sensor model (and the RSSI offset and '
                             'ceiling) to every node; remove them from the section or the file')
    return params


def geometry_parameters(geometry: RobotGeometry) -> dict[str, dict[str, float]]:
    """The robot's geometry as the parameters of the nodes that use it: the planner's
    footprint (eps from its edge) and antenna mount (the reads' bounds are from the antenna),
    the localizer's antenna mount (its scans' frame, the static transform of the antenna)."""
    a = geometry.antenna
    return {'rfid_planner': {'footprint_radius': float(geometry.footprint_radius),
                             'antenna_x': float(a.x), 'antenna_y': float(a.y),
                             'antenna_yaw': float(a.yaw)},
            'rfid_localizer': {'antenna.x': float(a.x), 'antenna.y': float(a.y),
                               'antenna.yaw': float(a.yaw)}}


def hardware_system(config: str, dry_run: bool | str | None = None,
                    overrides: dict[str, dict[str, object]] | None = None) -> list[NodeSpec]:
    """The four nodes on a real robot: the serial reader, the localizer, the planner and the
    motion executor on the base's cmd_vel and odometry; no simulator, no /clock
    (use_sim_time false). ``config`` is the robot file (see :func:`load_robot_config`);
    ``dry_run`` (None: the file's ``robot.dry_run``, default true) keeps the executor's output
    off: the system scans, locates and plans, and the base never moves. A dry run also fixes
    the antenna (``pointing: none``): base pointing would wait for turns that never come;
    ``pointing: ports`` (an antenna per scan angle on an LLRP reader) stays, as nothing moves.
    ``dry_run`` :data:`DRY_RUN_TURNS` (``turns``) lets the reader turn the robot in place to
    each scan angle (base pointing, so the bearings can be checked) and never drives: the
    planner commands :data:`PLANNED_MOTION` instead of ``cmd_motion``, which nothing executes.
    ``overrides`` (node -> {param: value}) come last. ``dry_run`` is given to the executor
    only when true: an executor that does not know it refuses to start, and so never drives.
    """
    loaded = load_robot_config(config)
    robot = loaded['robot']
    # Expanded here, not on loading: the calibration run itself (calibration_system) must
    # start whatever the file the robot file names holds, to write a new one.
    calibration = calibration_parameters(robot['calibration_file'], config, loaded['nodes'])
    nodes = {n: {**p, **calibration.get(n, {})} for n, p in loaded['nodes'].items()}
    geometry = geometry_parameters(loaded['geometry'])
    dry = robot['dry_run'] if dry_run is None else dry_run
    turns = dry == DRY_RUN_TURNS
    dry = bool(dry) and not turns
    overrides = overrides or {}
    if dry and overrides.get('motion_executor', {}).get('dry_run', True) is not True:
        # A dry run is the promise that nothing moves: an override cannot take it back.
        why = '--dry-run' if dry_run else f"{config}'s robot.dry_run: true"
        raise ValueError(f'{why} contradicts --set motion_executor.dry_run='
                         f'{overrides["motion_executor"]["dry_run"]}: drive with --drive')
    base_topics = (('cmd_vel', robot['cmd_vel_topic']), ('odom', robot['odom_topic']))
    odom = base_topics[1:]
    wall = {'use_sim_time': False}
    reader = {**wall, 'backend': 'serial', **nodes['rfid_reader']}
    if dry and reader.get('pointing') != 'ports':
        # An antenna per port moves nothing: a dry run keeps its bearings.
        reader['pointing'] = 'none'
    specs = [
        NodeSpec(*MOTION_EXECUTOR, 'motion_executor', 'motion_executor.yaml',
                 {**wall, **nodes['motion_executor'], **({'dry_run': True} if dry else {})},
                 base_topics),
        NodeSpec('rfid_mpc_planner', 'planner_node', 'rfid_planner', 'planner_node.yaml',
                 {**wall, **nodes['rfid_planner'], **geometry['rfid_planner']},
                 (('cmd_motion', PLANNED_MOTION),) if turns else ()),
        NodeSpec('rfid_localizer', 'localizer_node', 'rfid_localizer', 'localizer_node.yaml',
                 {**wall, **nodes['rfid_localizer'], **geometry['rfid_localizer']}, odom),
        NodeSpec('rfid_reader_driver', 'reader_node', 'rfid_reader', 'reader_node.yaml',
                 reader, odom),
    ]
    return check_system(couple_base_pointing([
        NodeSpec(s.package, s.executable, s.name, s.config,
                 {**s.parameters, **overrides.get(s.name, {})}, s.remappings)
        for s in specs]))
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


# --- the guided calibration -------------------------------------------------------------------

CALIBRATION_NODE = NodeSpec('rfid_localizer', 'guided_calibration', 'rfid_guided_calibration',
                            'guided_calibration.yaml')


def calibration_system(calibration: dict[str, object], config: str | None = None,
                       sim_truth: str | None = None, truth_seed: int = 0,
                       real_time_factor: float = 1.0) -> list[NodeSpec]:
    """The nodes of a guided calibration (``calibration``: the guided_calibration node's
    parameters, ``output`` and ``tag_distance`` among them): the reader and the motion
    executor, and the calibration node driving the base through the executor. On a robot
    (``config``, the robot file): its serial reader and executor sections, its base's topics,
    its antenna mount, the reader's pointing; the planner and the localizer do not run. In
    simulation (``sim_truth``, a ``sim.truth`` of the simulated reader such as
    ``physical-typical``): the simulated base and reader, the tag ``tag_distance`` m ahead of
    the robot's start. ValueError naming what is wrong."""
    if (config is None) == (sim_truth is None):
        raise ValueError('a calibration runs on a robot (its robot file) or in simulation '
                         '(a sim.truth), one of them')
    node = {**calibration}
    if sim_truth is not None:
        distance = float(node.get('tag_distance', 4.0))
        sim = {'use_sim_time': True}
        node.update(sim, pointing='base')
        return [
            NodeSpec('wmr_sim', 'wmr_sim_node', 'wmr_sim', 'wmr_sim_node.yaml',
                     {'real_time_factor': float(real_time_factor)}),
            NodeSpec(*MOTION_EXECUTOR, 'motion_executor', 'motion_executor.yaml',
                     {**sim, **_simulated_executor(real_time_factor)}),
            NodeSpec('rfid_reader_driver', 'reader_node', 'rfid_reader', 'reader_node.yaml',
                     {**sim, 'backend': 'sim', 'tag_x': distance, 'tag_y': 0.0,
                      'sim.truth': sim_truth, 'sim.truth_seed': int(truth_seed),
                      'pointing': 'base', 'scan_when_still': True}),
            NodeSpec(CALIBRATION_NODE.package, CALIBRATION_NODE.executable,
                     CALIBRATION_NODE.name, CALIBRATION_NODE.config, node),
        ]
    loaded = load_robot_config(config)
    robot, nodes = loaded['robot'], loaded['nodes']
    a = loaded['geometry'].antenna
    reader = {'use_sim_time': False, 'backend': 'serial', **nodes['rfid_reader']}
    pointing = reader.get('pointing', _reader_default('pointing'))
    node.update({'use_sim_time': False, 'pointing': pointing, 'antenna.x': float(a.x),
                 'antenna.y': float(a.y), 'antenna.yaw': float(a.yaw),
                 **{k: v for k, v in reader.items() if k.startswith('sensor.')}})
    base_topics = (('cmd_vel', robot['cmd_vel_topic']), ('odom', robot['odom_topic']))
    return [
        NodeSpec(*MOTION_EXECUTOR, 'motion_executor', 'motion_executor.yaml',
                 {'use_sim_time': False, **nodes['motion_executor']}, base_topics),
        NodeSpec('rfid_reader_driver', 'reader_node', 'rfid_reader', 'reader_node.yaml',
                 reader, base_topics[1:]),
        NodeSpec(CALIBRATION_NODE.package, CALIBRATION_NODE.executable,
                     CALIBRATION_NODE.name, CALIBRATION_NODE.config, node, base_topics[1:]),
    ]
