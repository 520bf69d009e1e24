"""bag_recorder: records every topic of a run to a ROS 2 bag (MCAP by default).

Discovers topics periodically (on the steady clock, so it works before /clock runs),
subscribes to each new one with raw=True (the serialized bytes go to the bag as received,
never deserialized) and writes each message with its receive time: simulated time when
``use_sim_time`` is set. Messages that arrive before the clock is set are counted and left
out. The bag is closed cleanly on shutdown.
"""

from __future__ import annotations

import importlib
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from rfid_core.bag import BagWriter, STORAGES
from rfid_ros.health import Health, OK, WARN
from rfid_ros.main import run_node
from rfid_ros.params import Param, Parameters

PARAMS = (
    Param('output', 'bag', 'Directory of the bag to write; must not exist yet.',
          read_only=True),
    Param('storage', 'mcap', 'Storage of the bag.', choices=STORAGES, read_only=True),
    Param('exclude', ('/rosout', '/parameter_events'),
          'Topics not recorded (full names, e.g. /rosout).'),
    Param('discovery_period', 0.25, 'How often new topics are looked for (s, wall clock).',
          0.01, 60.0, read_only=True),
    Param('queue_depth', 100, 'Subscription queue depth per topic.', 1, 10000,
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
    if not (package and kind == 'msg' and name.isidentifier()):
        raise ValueError(f'not a message type: {msgtype!r}')
    return getattr(importlib.import_module(f'{package}.msg'), name)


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
        self.health = Health(self, 'recorder', f'{p["storage"]} bag {p["output"]}',
                             status=self._status,
                             extra=lambda: {'topics': len(self._subs),
                                            'output': p['output']})
        self._subs: dict[str, object] = {}
        self._skipped: set[tuple[str, str]] = set()
        self._timer = self.create_timer(p['discovery_period'], self.discover,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.discover()

    def _status(self) -> tuple[bytes, str]:
        if self.writer.closed:
            return WARN, 'bag closed'
        return OK, f'recording {len(self._subs)} topics to {self.params["output"]}'

    @property
    def topics(self) -> dict[str, str]:
        """Topic to message type of every topic being recorded."""
        return self.writer.topics

    def discover(self) -> None:
        """Subscribe to topics that appeared since the last look."""
        if self.writer.closed:
            return
        exclude = set(self.params['exclude'])
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in exclude:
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
            if not self.writer.add_topic(topic, msgtype):
                self._skip(topic, msgtype, 'unknown_type',
                           f'{topic}: no definition of {msgtype} for the bag; not recorded')
                continue
            self._subs[topic] = self.create_subscription(
                cls, topic, lambda data, t=topic: self._on_message(t, data),
                self._qos(topic), raw=True)
            self.health.count('topics')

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
        if any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        return qos

    def _on_message(self, topic: str, data: bytes) -> None:
        if self.writer.closed:
            return
        stamp = self.get_clock().now().nanoseconds
        if stamp <= 0:
            self.health.problem('before_clock', f'{topic}: message before the clock is set; '
                                'not recorded')
            return
        if not isinstance(data, (bytes, bytearray, memoryview)):
            self.health.problem('not_raw', f'{topic}: not serialized bytes; not recorded')
            return
        try:
            self.writer.write(topic, stamp, data)
        except Exception as err:  # a full disk: counted, the run goes on
            self.health.problem('write_failed', f'{topic}: write failed: {err}')
            return
        self.health.count('messages')

    def close(self) -> None:
        """Stop recording and finish the bag."""
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._subs.clear()
        if not self.writer.closed:
            self.writer.close()
            total = sum(self.writer.counts.values())
            self.get_logger().info(f'wrote {total} messages on {len(self.writer.counts)} '
                                   f'topics to {self.params["output"]}')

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
