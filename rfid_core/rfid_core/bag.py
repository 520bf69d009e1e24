"""ROS 2 bags (ROS-free): write serialized messages, read them back.

Bags are rosbag2 directories (MCAP by default, sqlite3 on request) written with the rosbags
library, so `ros2 bag info`, `ros2 bag play` and Foxglove open them. The schema records come
from a typestore of ROS 2 Jazzy with the project's own messages (rfid_interfaces) registered
from their installed .msg files; any other package's messages are loaded from its installed
share directory the first time a topic of that type is seen.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
import sqlite3

STORAGES = ('mcap', 'sqlite3')
# What a storage raises when the disk refuses a write.
WRITE_ERRORS = (OSError, sqlite3.Error)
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
    out: dict[str, list[dict[str, object]]] = {}
    with _open_reader(path) as reader:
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

    What :meth:`flush` has put on disk stays readable however the writer ends: metadata.yaml
    is written at the start (then again at the end), and an MCAP bag's messages go to the
    file in whole chunks, so a bag that was never closed (SIGKILL, a full disk) is a valid
    prefix that :func:`recover_bag` (which :func:`read_messages` calls) finishes. The first
    write or flush that fails puts the writer in :attr:`failed`: later writes raise at once
    and :meth:`close` finishes the bag at its last flush.
    """

    def __init__(self, path: str | Path, storage: str = 'mcap', store=None,
                 metadata: dict[str, str] | None = None) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        if storage not in STORAGES:
            raise ValueError(f'storage must be one of {", ".join(STORAGES)}, got {storage!r}')
        self.path = Path(path)
        self.storage = storage
        self.store = store if store is not None else make_typestore()
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self._writer = Writer(self.path, version=9, storage_plugin=plugin)
        self.custom_data = {str(k): str(v) for k, v in (metadata or {}).items()}
        for key, value in self.custom_data.items():
            self._writer.set_custom_data(key, value)
        self._writer.open()
        self._connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.closed = False
        self.failed: Exception | None = None
        self.flushed = 0  # messages on disk (as of the last flush)
        self._good_end = 0  # the MCAP file's size after the last good flush
        try:
            _write_text(self.path / 'metadata.yaml', _metadata_text(
                self._writer.storage.path.name, storage, self.custom_data))
            self.flush()
        except WRITE_ERRORS as err:
            self._fail(err)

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

    def _check_open(self) -> None:
        if self.closed:
            raise ValueError(f'{self.path} is closed')
        if self.failed is not None:
            raise self.failed

    def _fail(self, err: Exception) -> None:
        if self.failed is None:
            self.failed = err

    def write(self, topic: str, stamp_ns: int, data: bytes) -> None:
        """Write one serialized message received at ``stamp_ns`` (ns); OSError when the bag
        cannot be written (then and from then on: see :attr:`failed`)."""
        self._check_open()
        try:
            self._writer.write(self._connections[topic], int(stamp_ns), bytes(data))
        except WRITE_ERRORS as err:
            self._fail(err)
            raise
        self.counts[topic] += 1

    def flush(self) -> None:
        """Put every message written so far on disk (as one MCAP chunk); OSError when the
        disk refuses it."""
        self._check_open()
        storage = self._writer.storage
        try:
            if self.storage == 'mcap':
                if storage.chunk.bio.tell():
                    storage.close_chunk()
                storage.bio.flush()
                self._good_end = storage.bio.tell()
            else:
                storage.conn.commit()
        except WRITE_ERRORS as err:
            self._fail(err)
            raise
        self.flushed = sum(self.counts.values())

    def write_message(self, topic: str, stamp_ns: int, msg: object, msgtype: str) -> None:
        """Serialize a typestore message and write it (the topic is added if new)."""
        if not self.add_topic(topic, msgtype):
            raise ValueError(f'unknown message type {msgtype}')
        self.write(topic, stamp_ns, self.store.serialize_cdr(msg, msgtype))

    def close(self) -> None:
        """Finish the bag (index, summary, metadata.yaml). Safe to call twice. A writer that
        failed finishes its bag at the last flush; OSError when even that cannot be written
        (the bag on disk is then still what :func:`recover_bag` reads)."""
        if self.closed:
            return
        self.closed = True
        if self.failed is None:
            try:
                self._writer.close()
                return
            except WRITE_ERRORS as err:
                self._fail(err)
        storage, self._writer.storage = self._writer.storage, None
        if storage is not None:
            with suppress(*WRITE_ERRORS):
                storage.abort()
        if self.storage == 'mcap':
            recover_bag(self.path, truncate_at=self._good_end or None)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + '.tmp')
    tmp.write_text(text, 'utf8')
    tmp.replace(path)


def _metadata_text(file_name: str, storage: str, custom_data: Mapping[str, str]) -> str:
    """The metadata.yaml of a bag being written (no message counted yet): what a bag that
    never closes keeps of its storage and custom data."""
    import yaml
    empty = {'starting_time': {'nanoseconds_since_epoch': 0}, 'duration': {'nanoseconds': 0},
             'message_count': 0}
    info = {'version': 9, 'storage_identifier': storage, 'relative_file_paths': [file_name],
            **empty, 'topics_with_message_count': [], 'compression_format': '',
            'compression_mode': '', 'files': [{'path': file_name, **empty}],
            'custom_data': dict(custom_data) or None, 'ros_distro': 'rosbags'}
    return yaml.safe_dump({'rosbag2_bagfile_information': info}, default_flow_style=False)


_MCAP_MAGIC = b'\x89MCAP0\r\n'


def _mcap_file(path: str | Path) -> Path | None:
    bag = _bag_dir(path)
    if bag.is_file():
        return bag if bag.suffix == '.mcap' else None
    files = sorted(bag.glob('*.mcap'))
    return files[0] if len(files) == 1 else None


def mcap_finished(path: str | Path) -> bool:
    """Whether the bag's MCAP file ends with its footer (closed cleanly); True for a bag
    that is not MCAP."""
    mcap = _mcap_file(path)
    if mcap is None:
        return True
    try:
        with mcap.open('rb') as f:
            size = f.seek(0, 2)
            f.seek(max(0, size - len(_MCAP_MAGIC)))
            return size > 2 * len(_MCAP_MAGIC) and f.read() == _MCAP_MAGIC
    except OSError:
        return True


def _scan_mcap(data: bytes):
    """The whole chunks of an MCAP file that was not finished: (schemas, channels, chunk
    index records, messages per channel, first and last log time, end of the last whole
    chunk and its message indexes)."""
    from io import BytesIO
    import struct

    from rosbags.rosbag2.storage_mcap import (
        Channel,
        DECOMPRESSORS,
        Schema,
        write_string,
        write_uint16,
        write_uint32,
        write_uint64,
    )
    u16, u32, u64 = (struct.Struct(f).unpack_from for f in ('<H', '<I', '<Q'))

    def string(buf: bytes, pos: int) -> tuple[bytes, int]:
        (n,) = u32(buf, pos)
        if pos + 4 + n > len(buf):
            raise ValueError('truncated string')
        return buf[pos + 4:pos + 4 + n], pos + 4 + n

    if not data.startswith(_MCAP_MAGIC) or len(data) < 17 or data[8] != 0x01:
        raise ValueError('not an MCAP file')
    pos = 17 + u64(data, 9)[0]
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    chunks: list[BytesIO] = []
    counts: dict[int, int] = {}
    times = [2**63 - 1, 0]
    good_end = pos
    pending = None
    while pos + 9 <= len(data):
        op, (size,) = data[pos], u64(data, pos + 1)
        end = pos + 9 + size
        if end > len(data):
            break
        body = data[pos + 9:end]
        if op == 0x07 and pending is not None:
            pending['indexes'][u16(body, 0)[0]] = pos
            pos = end
        elif op == 0x06 and pending is None:
            try:
                start, stop, usize = u64(body, 0)[0], u64(body, 8)[0], u64(body, 16)[0]
                compression, at = string(body, 28)
                (csize,) = u64(body, at)
                raw = DECOMPRESSORS[compression.decode()](body[at + 8:at + 8 + csize], usize)
                inner, ipos = {}, 0
                found: dict[int, int] = {}
                new_schemas, new_channels = {}, {}
                while ipos + 9 <= len(raw):
                    iop, (isize,) = raw[ipos], u64(raw, ipos + 1)
                    rec = raw[ipos + 9:ipos + 9 + isize]
                    if iop == 0x03:
                        sid = u16(rec, 0)[0]
                        name, at2 = string(rec, 2)
                        enc, at2 = string(rec, at2)
                        text, _ = string(rec, at2)
                        new_schemas[sid] = Schema(sid, name.decode(), enc.decode(),
                                                  text.decode())
                    elif iop == 0x04:
                        cid, sid = u16(rec, 0)[0], u16(rec, 2)[0]
                        topic, at2 = string(rec, 4)
                        enc, at2 = string(rec, at2)
                        meta, _ = string(rec, at2)
                        schema = {**schemas, **new_schemas}[sid]
                        new_channels[cid] = Channel(cid, schema.name, topic.decode(),
                                                    enc.decode(), meta)
                    elif iop == 0x05:
                        cid = u16(rec, 0)[0]
                        found[cid] = found.get(cid, 0) + 1
                    ipos += 9 + isize
                if ipos != len(raw) or len(raw) != usize:
                    raise ValueError('chunk does not parse')
            except (KeyError, ValueError, IndexError, struct.error, LookupError, OSError):
                break
            inner = {'start': start, 'stop': stop, 'usize': usize, 'csize': csize,
                     'compression': compression.decode(), 'found': found}
            pending = {'at': pos, 'end': end, 'chunk': inner, 'indexes': {},
                       'schemas': new_schemas, 'channels': new_channels}
            pos = end
        else:
            break
        if pending is not None and set(pending['indexes']) >= set(pending['chunk']['found']):
            c = pending['chunk']
            rec = BytesIO()
            for value in (c['start'], c['stop'], pending['at'], pending['end'] - pending['at']):
                write_uint64(rec, value)
            write_uint32(rec, len(pending['indexes']) * 10)
            for cid, offset in pending['indexes'].items():
                write_uint16(rec, cid)
                write_uint64(rec, offset)
            write_uint64(rec, pos - pending['end'])
            write_string(rec, c['compression'])
            write_uint64(rec, c['csize'])
            write_uint64(rec, c['usize'])
            chunks.append(rec)
            schemas.update(pending['schemas'])
            channels.update(pending['channels'])
            for cid, n in c['found'].items():
                counts[cid] = counts.get(cid, 0) + n
            if c['found']:
                times = [min(times[0], c['start']), max(times[1], c['stop'])]
            good_end = pos
            pending = None
    return schemas, channels, chunks, counts, times, good_end


def recover_bag(path: str | Path, truncate_at: int | None = None) -> int:
    """Finish an MCAP bag that was never closed (its writer killed, or out of disk): the
    file is cut after its last whole chunk (or at ``truncate_at``, a size known good) and
    given the index, summary and metadata.yaml a clean close writes, keeping the custom
    data of the metadata.yaml written at its start. The number of messages kept; 0 and
    nothing changed for a bag that is finished already. OSError when it cannot be
    written, ValueError when the file is not an MCAP bag."""
    from collections import defaultdict
    from io import BytesIO

    from rosbags.interfaces import (
        Connection,
        ConnectionExtRosbag2,
        MessageDefinition,
        MessageDefinitionFormat,
    )
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionMode
    from rosbags.rosbag2.storage_mcap import get_qos, McapWriter, PendingChunk
    import yaml
    bag = _bag_dir(path)
    mcap = _mcap_file(bag)
    if mcap is None:
        raise ValueError(f'{bag} holds no single MCAP file')
    if mcap_finished(mcap):
        return 0
    data = mcap.read_bytes()
    if truncate_at is not None:
        data = data[:truncate_at]
    schemas, channels, chunks, counts, times, good_end = _scan_mcap(data)
    del data
    custom = bag_metadata(bag)
    store = make_typestore()
    storage = McapWriter.__new__(McapWriter)
    storage.path = mcap
    storage.bio = mcap.open('r+b')
    try:
        storage.bio.truncate(good_end)
        storage.bio.seek(good_end)
        storage.schemas = [schemas[k] for k in sorted(schemas)]
        storage.channels = [channels[k] for k in sorted(channels)]
        storage.chunks = chunks
        storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        storage.compression = ''
        storage.message_start_time, storage.message_end_time = times
        storage.channel_stats = {cid: counts.get(cid, 0) for cid in channels}
        # A rosbags Writer in the state it had after its last chunk: its close() writes
        # the same summary and metadata.yaml as when nothing went wrong.
        writer = Writer.__new__(Writer)
        writer.path, writer.metapath = bag, bag / 'metadata.yaml'
        writer.version, writer.storage_plugin = 9, StoragePlugin.MCAP
        writer.compression_mode, writer.compression_format = CompressionMode.NONE, ''
        writer.storage, writer.custom_data = storage, custom
        writer.added_types = {c.schema for c in storage.channels}
        writer.min_timestamp, writer.max_timestamp = times
        writer.connections, writer.counts = [], {}
        for ch in storage.channels:
            digest = store.hash_rihs01(ch.schema) if ensure_type(store, ch.schema) else ''
            schema = next(s for s in storage.schemas if s.name == ch.schema)
            fmt = (MessageDefinitionFormat.MSG if schema.encoding == 'ros2msg'
                   else MessageDefinitionFormat.IDL)
            writer.connections.append(Connection(
                ch.id, ch.topic, ch.schema, MessageDefinition(fmt, schema.data), digest, 0,
                ConnectionExtRosbag2(ch.message_encoding, get_qos(ch.metadata)), writer))
            writer.counts[ch.id] = counts.get(ch.id, 0)
        writer.close()
    except (yaml.YAMLError, StopIteration, KeyError) as err:
        raise ValueError(f'{bag}: cannot be recovered: {err}') from None
    finally:
        storage.bio.close()
    return sum(counts.values())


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


@contextmanager
def _open_reader(path: str | Path) -> Iterator[object]:
    """A rosbags Reader of the bag at ``path``; a bag that was never closed is read from a
    finished copy of what it holds (see :func:`recover_bag`), the bag itself left as it is
    (its writer may still be running)."""
    import shutil
    import tempfile

    from rosbags.rosbag2 import Reader
    bag = _bag_dir(path)
    if mcap_finished(bag):
        with Reader(bag) as reader:
            yield reader
        return
    with tempfile.TemporaryDirectory(prefix='bag-recovered-') as tmp:
        copy = Path(tmp) / bag.name
        copy.mkdir()
        for item in bag.iterdir():
            if item.is_file() and item.suffix in ('.mcap', '.yaml'):
                shutil.copyfile(item, copy / item.name)
        recover_bag(copy)
        with Reader(copy) as reader:
            yield reader


def read_messages(path: str | Path, topics: Iterable[str] | None = None,
                  store=None) -> Iterator[BagMessage]:
    """Every message of the bag at ``path`` in receive-time order (only ``topics``, when
    given, with or without the leading slash). A message recorded with an older definition
    than the installed one is read with the bag's own; messages that do not decode are
    skipped. A bag that was never closed is read up to its last whole chunk."""
    store = store if store is not None else make_typestore()
    wanted = None if topics is None else {'/' + t.lstrip('/') for t in topics}
    with _open_reader(path) as reader:
        conns = [c for c in reader.connections
                 if (wanted is None or c.topic in wanted) and ensure_type(store, c.msgtype)]
        if not conns:
            return
        own: dict[int, object] = {}
        for conn, stamp, raw in reader.messages(connections=conns):
            try:
                msg = store.deserialize_cdr(raw, conn.msgtype)
            except Exception:
                # Recorded with another version of the message (RfidRead before its reader
                # fields): the bag's own schema reads it, with the fields it had then.
                if conn.id not in own:
                    own[conn.id] = _own_store(conn)
                if own[conn.id] is None:
                    continue
                try:
                    msg = own[conn.id].deserialize_cdr(raw, conn.msgtype)
                except Exception:
                    continue
            yield BagMessage(conn.topic, conn.msgtype, stamp, msg)


def _own_store(conn):
    """A typestore with the bag's own definition of ``conn``'s type, None when the bag has
    none or it cannot be parsed."""
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores
    msgdef = getattr(conn, 'msgdef', None)
    text = getattr(msgdef, 'data', '') if msgdef is not None else ''
    if not text:
        return None
    try:
        store = get_typestore(Stores.ROS2_JAZZY)
        store.register(get_types_from_msg(text, conn.msgtype))
        return store
    except Exception:
        return None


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
