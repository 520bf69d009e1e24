"""ROS 2 bags of a run (ROS-free): write serialized messages, read a run back as plain data.

Bags are rosbag2 directories (MCAP by default, sqlite3 on request) written with the rosbags
library, so `ros2 bag info`, `ros2 bag play` and Foxglove open them. The schema records come
from a typestore of ROS 2 Jazzy with the project's own messages (rfid_interfaces) registered
from their installed .msg files; any other package's messages are loaded from its installed
share directory the first time a topic of that type is seen.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
import math
from pathlib import Path

from rfid_core.kinematics import Pose2D, yaw_from_quaternion

STORAGES = ('mcap', 'sqlite3')
PROJECT_PACKAGES = ('rfid_interfaces',)

TRUTH_TOPIC = 'ground_truth/pose'
ODOM_TOPIC = 'odom'
ESTIMATE_TOPIC = 'rfid/estimate'
COMMAND_TOPIC = 'cmd_motion'
PLAN_TOPIC = 'rfid/plan'

# MotionCommand.mode
MOVE = 0
STOP = 1


def _msg_dir(package: str) -> Path | None:
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(package)) / 'msg'
    except (ImportError, LookupError, ValueError):
        return None


def register_package(store, package: str) -> int:
    """Register every .msg of an installed ``package`` in ``store``; the number registered."""
    from rosbags.typesys import get_types_from_msg
    folder = _msg_dir(package)
    if folder is None or not folder.is_dir():
        return 0
    types = {}
    for path in sorted(folder.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'{package}/msg/{path.stem}'))
    store.register(types)
    return len(types)


def make_typestore():
    """A typestore of ROS 2 Jazzy with the project's message packages registered."""
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    for package in PROJECT_PACKAGES:
        register_package(store, package)
    return store


def ensure_type(store, msgtype: str) -> bool:
    """Whether ``store`` can describe ``msgtype`` (``pkg/msg/Name``), loading its package's
    installed definitions when it is not known yet."""
    if msgtype not in store.types:
        package, _, _ = msgtype.partition('/')
        if not package:
            return False
        try:
            register_package(store, package)
        except Exception:  # a definition rosbags cannot parse: the type stays unknown
            return False
    if msgtype not in store.types:
        return False
    try:
        store.generate_msgdef(msgtype, ros_version=2)
    except Exception:  # depends on a type nobody could load
        return False
    return True


class BagWriter:
    """One bag being written: topics are added once, messages are serialized CDR bytes.

    ``path`` must not exist (rosbag2 never overwrites a bag). ``metadata`` lands in the
    bag's custom data (metadata.yaml), e.g. the tag position of a simulated run.
    """

    def __init__(self, path: str | Path, storage: str = 'mcap', store=None,
                 metadata: dict[str, str] | None = None) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        if storage not in STORAGES:
            raise ValueError(f'storage must be one of {", ".join(STORAGES)}, got {storage!r}')
        self.path = Path(path)
        self.store = store if store is not None else make_typestore()
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self._writer = Writer(self.path, version=9, storage_plugin=plugin)
        for key, value in (metadata or {}).items():
            self._writer.set_custom_data(str(key), str(value))
        self._writer.open()
        self._connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    @property
    def topics(self) -> dict[str, str]:
        """Topic name to message type of every topic added."""
        return {t: c.msgtype for t, c in self._connections.items()}

    def add_topic(self, topic: str, msgtype: str) -> bool:
        """Add a topic of ``msgtype``; False (nothing added) when the type is unknown."""
        if topic in self._connections:
            return self._connections[topic].msgtype == msgtype
        if self.closed or not ensure_type(self.store, msgtype):
            return False
        self._connections[topic] = self._writer.add_connection(topic, msgtype,
                                                               typestore=self.store)
        self.counts[topic] = 0
        return True

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """Write one serialized message received at ``stamp_ns`` (ns)."""
        if self.closed:
            raise ValueError(f'{self.path} is closed')
        self._writer.write(self._connections[topic], int(stamp_ns), bytes(data))
        self.counts[topic] += 1

    def write_message(self, topic: str, stamp_ns: int, msg: object, msgtype: str) -> None:
        """Serialize a typestore message and write it (the topic is added if new)."""
        if not self.add_topic(topic, msgtype):
            raise ValueError(f'unknown message type {msgtype}')
        self.write(topic, stamp_ns, self.store.serialize_cdr(msg, msgtype))

    def close(self) -> None:
        """Finish the bag (index, summary, metadata.yaml). Safe to call twice."""
        if not self.closed:
            self.closed = True
            self._writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class BagMessage:
    """One message read back: topic, type, receive time (ns) and the decoded message."""

    topic: str
    msgtype: str
    stamp_ns: int
    msg: object


def _bag_dir(path: str | Path) -> Path:
    bag = Path(path)
    if bag.is_file() and bag.suffix in ('.mcap', '.db3', '.yaml'):
        bag = bag.parent
    return bag


def read_messages(path: str | Path, topics: Iterable[str] | None = None,
                  store=None) -> Iterator[BagMessage]:
    """Every message of the bag at ``path`` in receive-time order (only ``topics``, when
    given, with or without the leading slash). Messages that do not decode are skipped."""
    from rosbags.rosbag2 import Reader
    store = store if store is not None else make_typestore()
    wanted = None if topics is None else {'/' + t.lstrip('/') for t in topics}
    with Reader(_bag_dir(path)) as reader:
        conns = [c for c in reader.connections
                 if (wanted is None or c.topic in wanted) and ensure_type(store, c.msgtype)]
        if not conns:
            return
        for conn, stamp, raw in reader.messages(connections=conns):
            try:
                msg = store.deserialize_cdr(raw, conn.msgtype)
            except Exception:
                continue
            yield BagMessage(conn.topic, conn.msgtype, stamp, msg)


def bag_metadata(path: str | Path) -> dict[str, str]:
    """The bag's custom data from its metadata.yaml (empty when it has none)."""
    import yaml
    meta = _bag_dir(path) / 'metadata.yaml'
    try:
        info = yaml.safe_load(meta.read_text()).get('rosbag2_bagfile_information', {})
    except (OSError, AttributeError, yaml.YAMLError):
        return {}
    custom = info.get('custom_data') if isinstance(info, dict) else None
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}


# ---------------------------------------------------------------------------- a run as data


@dataclass(frozen=True)
class PoseSample:
    """A pose at a time (s): (x, y, yaw) in the world (truth) or odom frame."""

    t: float
    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class EstimateSample:
    """A TargetEstimate: range and bearing in the base frame at the scan, with stddevs."""

    t: float
    scan_id: int
    found: bool
    range: float
    bearing: float
    range_stddev: float
    bearing_stddev: float
    method: str


@dataclass(frozen=True)
class CommandSample:
    """A MotionCommand: MOVE (turn ``heading``, drive ``distance``) or STOP (``reason``)."""

    t: float
    mode: int
    heading: float
    distance: float
    duration: float
    next_heading: float
    next_distance: float
    scan_id: int
    reason: str


@dataclass(frozen=True)
class PlanSample:
    """A planned path (rfid/plan): the poses (x, y, yaw) in the base frame at planning."""

    t: float
    poses: tuple[tuple[float, float, float], ...]


@dataclass
class RunData:
    """What a bag holds of an approach, in time order."""

    truth: list[PoseSample] = field(default_factory=list)
    odom: list[PoseSample] = field(default_factory=list)
    estimates: list[EstimateSample] = field(default_factory=list)
    commands: list[CommandSample] = field(default_factory=list)
    plans: list[PlanSample] = field(default_factory=list)
    target: tuple[float, float] | None = None
    eps: float = 0.30
    dropped: int = 0   # messages of the run's topics that were malformed or non-finite

    @property
    def moves(self) -> list[CommandSample]:
        """The MOVE commands: one per window."""
        return [c for c in self.commands if c.mode == MOVE]

    def truth_at(self, t: float) -> PoseSample | None:
        """The last true pose at or before ``t`` (the first one if none is earlier)."""
        best = None
        for p in self.truth:
            if p.t <= t + 1e-9 or best is None:
                best = p
            if p.t > t:
                break
        return best


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _pose(p, q) -> tuple[float, float, float] | None:
    if not _finite(p.x, p.y, q.x, q.y, q.z, q.w) or (q.x, q.y, q.z, q.w) == (0, 0, 0, 0):
        return None
    return (float(p.x), float(p.y), yaw_from_quaternion(q.x, q.y, q.z, q.w))


def _float(text: str | None) -> float | None:
    try:
        value = float(text) if text is not None else math.nan
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def read_run(path: str | Path, namespace: str = '') -> RunData:
    """The run recorded in the bag at ``path``: true and odom paths, estimates, commands,
    plans, and the tag position and stop radius when the bag's metadata has them
    (``target_x``, ``target_y``, ``eps``). Times are receive times (s); the robot's topics
    are looked up under ``namespace``. Malformed messages are counted in ``dropped``."""
    ns = '/' + namespace.strip('/') + '/' if namespace.strip('/') else '/'
    topics = {ns + t: t for t in (TRUTH_TOPIC, ODOM_TOPIC, ESTIMATE_TOPIC, COMMAND_TOPIC,
                                  PLAN_TOPIC)}
    data = RunData()
    meta = bag_metadata(path)
    tx, ty = _float(meta.get('target_x')), _float(meta.get('target_y'))
    if tx is not None and ty is not None:
        data.target = (tx, ty)
    eps = _float(meta.get('eps'))
    if eps is not None and eps > 0.0:
        data.eps = eps
    for m in read_messages(path, topics):
        kind, t, msg = topics[m.topic], m.stamp_ns * 1e-9, m.msg
        try:
            if kind == TRUTH_TOPIC and (pose := _pose(msg.pose.position,
                                                      msg.pose.orientation)):
                data.truth.append(PoseSample(t, *pose))
            elif kind == ODOM_TOPIC and (pose := _pose(msg.pose.pose.position,
                                                       msg.pose.pose.orientation)):
                data.odom.append(PoseSample(t, *pose))
            elif kind == ESTIMATE_TOPIC:
                data.estimates.append(EstimateSample(
                    t, int(msg.scan_id), bool(msg.found), float(msg.range), float(msg.bearing),
                    float(msg.range_stddev), float(msg.bearing_stddev), str(msg.method)))
            elif kind == COMMAND_TOPIC and msg.mode in (MOVE, STOP):
                data.commands.append(CommandSample(
                    t, int(msg.mode), float(msg.heading), float(msg.distance),
                    float(msg.duration), float(msg.next_heading), float(msg.next_distance),
                    int(msg.scan_id), str(msg.reason)))
            elif kind == PLAN_TOPIC:
                poses = tuple(_pose(p.pose.position, p.pose.orientation) for p in msg.poses)
                if poses and all(poses):
                    data.plans.append(PlanSample(t, poses))
                else:
                    data.dropped += 1
            else:
                data.dropped += 1
        except (AttributeError, TypeError, ValueError):
            data.dropped += 1
    return data


def plan_in_world(plan: PlanSample, pose: Pose2D) -> list[tuple[float, float]]:
    """A plan's poses in the world, the base at ``pose`` when it was planned."""
    return [pose.to_world(x, y) for x, y, _ in plan.poses]
