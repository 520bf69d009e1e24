"""ROS 2 bags (ROS-free): write serialized messages, read them back.

Bags are rosbag2 directories (MCAP by default, sqlite3 on request) written with the rosbags
library, so `ros2 bag info`, `ros2 bag play` and Foxglove open them. The schema records come
from a typestore of ROS 2 Jazzy with the project's own messages (rfid_interfaces) registered
from their installed .msg files; any other package's messages are loaded from its installed
share directory the first time a topic of that type is seen.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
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
