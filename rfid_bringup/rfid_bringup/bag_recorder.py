"""bag_recorder: records every topic of a run to a ROS 2 bag (MCAP by default).

Discovers topics periodically (on the steady clock, so it works before /clock runs),
subscribes to each new one with raw=True (the serialized bytes go to the bag as received,
never deserialized) and writes each message with its receive time: simulated time when
``use_sim_time`` is set. Messages that arrive before the clock is set are counted and left
out. The bag is closed cleanly on shutdown, and what reached the disk stays readable however
the recorder ends: the messages go to disk every ``flush_period`` (whole MCAP chunks after a
metadata.yaml written at the start), so a recorder killed (SIGKILL) leaves a bag that
rfid_core.bag reads up to its last flush, and a disk that refuses a write (full) stops the
recording at ERROR, the bag finished at its last flush.
"""

from __future__ import annotations

import importlib
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool

from rfid_core.bag import BagWriter, ensure_type, STORAGES, WRITE_ERRORS
from rfid_core.names import ROS_TOPICS, SHARED_TOPICS
from rfid_ros.health import ERROR, Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters

PARAMS = (
    Param('output', 'bag', 'Directory of the bag to write; must not exist yet.',
          read_only=True),
    Param('storage', 'mcap', 'Storage of the bag.', choices=STORAGES, read_only=True),
    Param('exclude', ROS_TOPICS,
          'Topics not recorded (full names, e.g. /rosout).'),
    Param('discovery_period', 0.25, 'How often new topics are looked for (s, wall clock).',
          0.01, 60.0, read_only=True),
    Param('flush_period', 1.0, 'How often what was received is put on disk (s, wall clock): '
          'what a recorder that is killed can lose.', 0.05, 60.0, read_only=True),
    Param('queue_depth', 100, 'Subscription queue depth per volatile topic (a transient-'
          'local one keeps all its publishers replay).', 1, 10000,
          read_only=True),
    Param('expect', [''],
          'Topics that must be recorded before the recorder is ready: each subscribed and '
          'matched with a publisher (then ready is published, latched, on ~/ready).',
          read_only=True),
    Param('metadata', '',
          "key=value pairs, comma-separated, stored as the bag's custom data "
          '(e.g. target_x=1.2,target_y=-1.5,eps=0.3).', read_only=True),
)


def parse_metadata(text: str) -> dict[str, str]:
    """``'a=1, b=2'`` -> ``{'a': '1', 'b': '2'}``; ValueError on an item without ``=``."""
    out = {}
    for item in text.split(','):
        if not item.strip():
            continue
        key, sep, value = item.partition('=')
        if not sep or not key.strip():
            raise ValueError(f'metadata wants key=value items, got {item.strip()!r}')
        out[key.strip()] = value.strip()
    return out


def message_class(msgtype: str) -> type:
    """The Python class of ``pkg/msg/Name`` (as rosidl_runtime_py's get_message finds it);
    ImportError / AttributeError / ValueError when there is none."""
    package, kind, name = (msgtype.split('/') + ['', ''])[:3]
    if kind == 'action' and name.isidentifier() and '_' in name:
        # An action's topics: pkg/action/Name_FeedbackMessage is Name.Impl.FeedbackMessage.
        action, _, part = name.rpartition('_')
        return getattr(getattr(importlib.import_module(f'{package}.action'), action).Impl,
                       part)
    if not (package and kind == 'msg' and name.isidentifier()):
        raise ValueError(f'not a message type: {msgtype!r}')
    return getattr(importlib.import_module(f'{package}.msg'), name)


# Messages remembered per re-subscribed topic to write each once (more than a publisher keeps).
_DEDUPE_KEPT = 20000


def message_id(data: bytes, info: object) -> tuple[int, int, int] | None:
    """What tells one message from another sent with the same bytes: its publisher's
    source timestamp and sequence number (the same in a transient-local replay); None when
    the middleware does not say them."""
    if not isinstance(info, dict):
        return None
    stamp, seq = info.get('source_timestamp'), info.get('publication_sequence_number')
    if not isinstance(stamp, int) or not isinstance(seq, int) or stamp <= 0:
        return None
    return stamp, seq, hash(bytes(data))


def _ns(duration) -> int:
    return int(getattr(duration, 'nanoseconds', 0))


def _qos_dict(q) -> dict[str, object]:
    """An rclpy QoSProfile as rfid_core.bag.qos_profile takes it."""
    return {'history': int(q.history), 'depth': int(q.depth),
            'reliability': int(q.reliability), 'durability': int(q.durability),
            'liveliness': int(q.liveliness), 'deadline_ns': _ns(q.deadline),
            'lifespan_ns': _ns(q.lifespan),
            'liveliness_lease_ns': _ns(q.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(q.avoid_ros_namespace_conventions)}


def _check(values) -> str | None:
    try:
        parse_metadata(values['metadata'])
    except ValueError as err:
        return str(err)
    return None


class BagRecorder(Node):
    """Subscribes to every topic it discovers and writes what arrives to one bag."""

    def __init__(self, **kwargs) -> None:
        super().__init__('bag_recorder', **kwargs)
        self.params = Parameters(self, PARAMS, cross_check=_check)
        p = self.params
        try:
            self.writer = BagWriter(p['output'], p['storage'],
                                    metadata=parse_metadata(p['metadata']))
        except Exception as err:  # an existing bag, an unwritable directory
            raise ValueError(f'cannot open the bag {p["output"]!r}: {err}') from None
        self._lost = 0  # messages received after the bag could no longer be written
        self._failure: Exception | None = None  # the first write the disk refused
        self.health = Health(self, 'recorder', f'{p["storage"]} bag {p["output"]}',
                             status=self._status,
                             extra=lambda: {'topics': len(self._subs),
                                            'output': p['output'], 'ready': self.ready,
                                            'on_disk': self.writer.flushed,
                                            'waiting_for': ' '.join(self.waiting_for())})
        self._subs: dict[str, object] = {}
        # Volatile subscriptions a transient-local one replaced, kept for one more discovery
        # period: what is queued in a subscription is lost with it.
        self._retired: list[object] = []
        self._handled = 0  # messages taken from the subscriptions (see drain_progress)
        self._types: dict[str, str] = {}
        # Topics subscribed again as transient local, and what each has received lately.
        self._latched: set[str] = set()
        self._seen: dict[str, dict[int, None]] = {}
        self.ready = False
        self._ready_pub = self.create_publisher(Bool, '~/ready', QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._skipped: set[tuple[str, str]] = set()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(p['discovery_period'], self.discover, clock=steady)
        self._flush_timer = self.create_timer(p['flush_period'], self.flush, clock=steady)
        if self.writer.failed is not None:
            self._write_failed(self.writer.failed)
        self.discover()

    def _status(self) -> tuple[bytes, str]:
        if self._failure is not None:
            return ERROR, (f'bag write failed ({self._failure}): not recording; the bag '
                           f'keeps {self.writer.flushed} messages, {self._lost} lost')
        if self.writer.closed:
            return WARN, 'bag closed'
        if not self.ready:
            return OK, f'not ready: waiting for {" ".join(self.waiting_for())}'
        return OK, f'recording {len(self._subs)} topics to {self.params["output"]}'

    @property
    def topics(self) -> dict[str, str]:
        """Topic to message type of every topic being recorded."""
        return dict(self._types)

    def expected(self) -> list[str]:
        """The topics that must be recorded before the recorder is ready."""
        return [t for t in self.params['expect'] if t]

    def waiting_for(self) -> list[str]:
        """Expected topics not recorded yet: not subscribed, or no publisher matched."""
        return [t for t in self.expected()
                if t not in self._subs or self._subs[t].get_publisher_count() < 1]

    def _check_ready(self) -> None:
        if (not self.ready and not self.writer.closed and self._failure is None
                and not self.waiting_for()):
            self.ready = True
            self._ready_pub.publish(Bool(data=True))
            self.get_logger().info(f'ready: recording {len(self._subs)} topics')

    def discover(self) -> None:
        """Subscribe to topics that appeared since the last look; add each to the bag once
        its publishers (and the QoS they offer) are known."""
        if self.writer.closed:
            return
        for old in self._retired:
            self.destroy_subscription(old)
        self._retired.clear()
        for topic in [t for t in self._types if t not in self.writer.topics]:
            if self.count_publishers(topic):
                self._add(topic)
        for topic in [t for t in self._subs if t not in self._latched]:
            if self._qos(topic).durability == DurabilityPolicy.TRANSIENT_LOCAL:
                self._resubscribe(topic)
        self._discover()
        self._check_ready()

    def _discover(self) -> None:
        exclude = set(self.params['exclude'])
        ns = self.get_namespace()
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in exclude:
                continue
            # Under a namespace, the robot's own topics and the shared ones; not another's.
            # under a namespace: the robot's own topics and the ones every robot shares
            if ns != '/' and not (topic.startswith(ns + '/') or topic in SHARED_TOPICS):
                continue
            msgtype = types[0]
            if (topic, msgtype) in self._skipped:
                continue
            if len(types) > 1:
                self.health.problem('mixed_types', f'{topic} has several types '
                                    f'({", ".join(types)}); recording {msgtype} only')
            try:
                cls = message_class(msgtype)
            except (AttributeError, ImportError, ValueError):
                self._skip(topic, msgtype, 'unknown_type',
                           f'{topic}: type {msgtype} is not importable; not recorded')
                continue
            if not ensure_type(self.writer.store, msgtype):
                self._skip(topic, msgtype, 'unknown_type',
                           f'{topic}: no definition of {msgtype} for the bag; not recorded')
                continue
            self._types[topic] = msgtype
            if self.count_publishers(topic) and not self._add(topic):
                continue
            qos = self._qos(topic)
            self._subs[topic] = self.create_subscription(
                cls, topic, lambda data, info, t=topic: self._on_message(t, data, info), qos,
                raw=True)
            if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                self._latched.add(topic)
            elif not self.count_publishers(topic):
                # Its publishers may turn out to keep their history: remember what arrives,
                # so that their replay (see _resubscribe) is not written twice.
                self._seen[topic] = {}
            self.health.count('topics')

    def _resubscribe(self, topic: str) -> None:
        """Subscribed (volatile) before its publishers appeared, and they keep what they
        published (transient local): subscribe again as transient local so that what was
        published before this reader matched is recorded too; what arrives twice (already
        received, then replayed from the publishers' history: the same publisher's source
        stamp and sequence number) is written once."""
        self._latched.add(topic)
        self._seen.setdefault(topic, {})
        old = self._subs.pop(topic)
        self._subs[topic] = self.create_subscription(
            message_class(self._types[topic]), topic,
            lambda data, info, t=topic: self._on_message(t, data, info), self._qos(topic),
            raw=True)
        # Destroyed at the next discovery, not now: what has reached it and not yet its
        # callback would be lost (both deliver the same messages: written once).
        self._retired.append(old)

    def _duplicate(self, topic: str, data: bytes, info: object) -> bool:
        seen = self._seen.get(topic)
        if seen is None:
            return False
        # By content alone, repeated identical messages (a stream of zero Twists) would be
        # taken for a replay: only the same message of the same publisher is one.
        key = message_id(data, info)
        if key is None:
            return False
        if key in seen:
            return True
        seen[key] = None
        while len(seen) > _DEDUPE_KEPT:
            seen.pop(next(iter(seen)))
        return False

    def _add(self, topic: str) -> bool:
        """The topic into the bag with the QoS its publishers offer now."""
        offered = [_qos_dict(i.qos_profile) for i in self.get_publishers_info_by_topic(topic)]
        msgtype = self._types[topic]
        if self.writer.add_topic(topic, msgtype, offered):
            return True
        del self._types[topic]
        sub = self._subs.pop(topic, None)
        if sub is not None:
            self.destroy_subscription(sub)
        self._skip(topic, msgtype, 'unknown_type',
                   f'{topic}: no definition of {msgtype} for the bag; not recorded')
        return False

    def _skip(self, topic: str, msgtype: str, counter: str, message: str) -> None:
        self._skipped.add((topic, msgtype))
        self.health.problem(counter, message)

    def _qos(self, topic: str) -> QoSProfile:
        """Reliable and volatile unless every publisher is transient-local (then latched
        messages are recorded too) or one is best-effort (then a reliable reader would never
        match it)."""
        qos = QoSProfile(depth=self.params['queue_depth'])
        infos = self.get_publishers_info_by_topic(topic)
        if infos and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                         for i in infos):
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
            # Room for the whole history the publishers replay on matching, in one burst:
            # discovery does not carry their depth (the graph reports 0), so keep all.
            qos.history = HistoryPolicy.KEEP_ALL
        if any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        return qos

    def _on_message(self, topic: str, data: bytes, info: object = None) -> None:
        self._handled += 1
        if self.writer.closed:
            return
        if self._failure is not None:
            self._lost += 1
            return
        stamp = self.get_clock().now().nanoseconds
        if stamp <= 0:
            self.health.problem('before_clock', f'{topic}: message before the clock is set; '
                                'not recorded')
            return
        if not isinstance(data, (bytes, bytearray, memoryview)):
            self.health.problem('not_raw', f'{topic}: not serialized bytes; not recorded')
            return
        if self._duplicate(topic, data, info):
            self.health.count('duplicates')
            return
        if topic not in self.writer.topics and (topic not in self._types
                                                or not self._add(topic)):
            return  # the first message came before its publisher was seen, and no type
        try:
            self.writer.write(topic, stamp, data)
        except WRITE_ERRORS as err:  # a full disk: the run goes on, not its recording
            self._lost += 1
            self._write_failed(err)
            return
        self.health.count('messages')

    def flush(self) -> None:
        """Put what was received on disk (the flush timer's callback)."""
        if self.writer.closed or self._failure is not None:
            return
        try:
            self.writer.flush()
        except WRITE_ERRORS as err:
            self._write_failed(err)

    def _write_failed(self, err: Exception) -> None:
        """The first write the disk refused: said once, at ERROR; recording stops."""
        if self._failure is not None:
            return
        self._failure = err
        self.health.count('write_failed')
        self.get_logger().error(
            f'cannot write the bag {self.params["output"]}: {err}; recording stopped, the '
            f'bag keeps the {self.writer.flushed} messages written before')
        self.health.publish()

    def close(self) -> None:
        """Stop recording and finish the bag."""
        for sub in [*self._subs.values(), *self._retired]:
            self.destroy_subscription(sub)
        self._subs.clear()
        self._retired.clear()
        if self.writer.closed:
            return
        failed = self._failure
        try:
            self.writer.close()
        except WRITE_ERRORS as err:
            self.get_logger().error(
                f'cannot finish the bag {self.params["output"]}: {err}; it holds the '
                f'{self.writer.flushed} messages written before (read by rfid_core.bag, '
                'which finishes a copy)')
            return
        if failed is not None:
            self.get_logger().error(
                f'the bag {self.params["output"]} holds the {self.writer.flushed} messages '
                f'written before the disk refused a write ({failed}); {self._lost} lost')
            return
        total = sum(self.writer.counts.values())
        self.get_logger().info(f'wrote {total} messages on {len(self.writer.counts)} '
                               f'topics to {self.params["output"]}')

    def drain_progress(self) -> int:
        """Messages handled so far: run_node spins on after a signal while this grows, so
        what already reached the recorder (e.g. the reader's last reads, queued behind a
        /diagnostics message) is written before the bag is closed."""
        return self._handled

    def on_shutdown(self) -> None:
        """run_node's hook: the bag is finished before the node goes."""
        self.close()

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Entry point of `ros2 run rfid_bringup bag_recorder`."""
    return run_node(BagRecorder, 'bag_recorder', args)


if __name__ == '__main__':
    sys.exit(main())
