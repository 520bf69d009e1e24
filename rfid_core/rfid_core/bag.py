"""ROS 2 bags (ROS-free): write serialized messages, read them back.

Bags are rosbag2 directories (MCAP by default, sqlite3 on request) written with the rosbags
library, so `ros2 bag info`, `ros2 bag play` and Foxglove open them. The schema records come
from a typestore of ROS 2 Jazzy with the project's own messages (rfid_interfaces) registered
from their installed .msg files; any other package's messages are loaded from its installed
share directory the first time a topic of that type is seen.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

STORAGES = ('mcap', 'sqlite3')
PROJECT_PACKAGES = ('rfid_interfaces',)



def _msg_dir(package: str) -> Path | None:
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(package)) / 'msg'
    except (ImportError, LookupError, ValueError):
        return None


def _action_types(package: str, name: str, text: str) -> dict:
    """The topic types of one .action: ``pkg/action/Name_Goal``, ``_Result``, ``_Feedback``
    and ``_FeedbackMessage`` (what the action's feedback topic carries)."""
    from rosbags.typesys import get_types_from_msg
    parts = (text.split('\n---') + ['', ''])[:3]
    types = {}
    for part, suffix in zip(parts, ('Goal', 'Result', 'Feedback'), strict=True):
        # Parsed as a msg of the package so that bare names resolve to pkg/msg/...; kept
        # under msg/ too, since a bag's schema text can only name nested types of msg/.
        parsed = get_types_from_msg(part, f'{package}/msg/{name}_{suffix}')
        types.update(parsed)
        types.update({k.replace('/msg/', '/action/', 1): v for k, v in parsed.items()})
    types.update(get_types_from_msg(
        f'unique_identifier_msgs/msg/UUID goal_id\n{package}/msg/{name}_Feedback feedback',
        f'{package}/action/{name}_FeedbackMessage'))
    return types


def register_package(store, package: str) -> int:
    """Register every .msg (and the topic types of every .action) of an installed
    ``package`` in ``store``; the number registered."""
    from rosbags.typesys import get_types_from_msg
    folder = _msg_dir(package)
    if folder is None or not folder.is_dir():
        return 0
    types = {}
    for path in sorted(folder.glob('*.msg')):
        types.update(get_types_from_msg(path.read_text(), f'{package}/msg/{path.stem}'))
    for path in sorted((folder.parent / 'action').glob('*.action')):
        types.update(_action_types(package, path.stem, path.read_text()))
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


_INFINITE = (2147483647, 4294967295)  # how rosbag2 writes an infinite duration


def _duration(ns: object):
    from rosbags.interfaces import QosTime
    if not isinstance(ns, int) or ns < 0 or ns >= 2**63 - 1:
        return QosTime(*_INFINITE) if isinstance(ns, int) and ns > 0 else QosTime(0, 0)
    sec, nsec = divmod(ns, 1_000_000_000)
    return QosTime(*_INFINITE) if sec > _INFINITE[0] else QosTime(int(sec), int(nsec))


def qos_profile(q: Mapping[str, object]):
    """A rosbags Qos from a dict of rmw's numbers: history, depth, reliability, durability,
    liveliness (their enum values) and deadline_ns, lifespan_ns, liveliness_lease_ns."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability

    def enum(kind, key, default):
        try:
            return kind(int(q.get(key, default)))
        except (TypeError, ValueError):
            return kind(default)

    return Qos(enum(QosHistory, 'history', 1), int(q.get('depth', 0) or 0),
               enum(QosReliability, 'reliability', 1), enum(QosDurability, 'durability', 2),
               _duration(q.get('deadline_ns', 0)), _duration(q.get('lifespan_ns', 0)),
               enum(QosLiveliness, 'liveliness', 1), _duration(q.get('liveliness_lease_ns', 0)),
               bool(q.get('avoid_ros_namespace_conventions', False)))


def offered_qos(path: str | Path) -> dict[str, list[dict[str, object]]]:
    """Topic to the QoS profiles its publishers offered, as the bag's metadata holds them
    (durability, reliability, ... as names: ``{'durability': 'transient_local', ...}``)."""
    from rosbags.rosbag2 import Reader
    out: dict[str, list[dict[str, object]]] = {}
    with Reader(_bag_dir(path)) as reader:
        for conn in reader.connections:
            profiles = getattr(conn.ext, 'offered_qos_profiles', []) or []
            out[conn.topic] = [{'durability': p.durability.name.lower(),
                                'reliability': p.reliability.name.lower(),
                                'history': p.history.name.lower(), 'depth': p.depth,
                                'liveliness': p.liveliness.name.lower()} for p in profiles]
    return out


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

    def add_topic(self, topic: str, msgtype: str,
                  qos: Sequence[Mapping[str, object]] = ()) -> bool:
        """Add a topic of ``msgtype`` with the QoS its publishers offer (``qos``: one dict
        per publisher, see :func:`qos_profile`; `ros2 bag play` replays with it, so latched
        topics replay latched); False (nothing added) when the type is unknown."""
        if topic in self._connections:
            return self._connections[topic].msgtype == msgtype
        if self.closed or not ensure_type(self.store, msgtype):
            return False
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.store,
            offered_qos_profiles=[qos_profile(q) for q in qos])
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
