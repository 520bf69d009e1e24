"""bag_recorder in-process: discovers the topics, records the raw messages, closes the bag."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from rfid_bringup.bag_recorder import BagRecorder, parse_metadata
from rfid_core.bag import bag_metadata, read_messages
from rfid_interfaces.msg import MotionCommand, TargetEstimate
from rfid_ros.health import ERROR
from rfid_ros.params import ParameterError
from rfid_ros.testing import spin_until

NS = '/t_bagrec'


def _recorder(context, output, namespace: str = NS, **values) -> BagRecorder:
    # A recorder under a namespace records its robot's topics (and the shared ones) only.
    params = {'output': str(output), 'discovery_period': 0.05, **values}
    return BagRecorder(context=context, namespace=namespace,
                       parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def test_recorder_writes_what_was_published(context, tmp_path):
    bag = tmp_path / 'bag'
    rec = _recorder(context, bag, metadata='target_x=1.2, target_y=-1.5',
                    exclude=['/rosout', '/parameter_events', f'{NS}/ignored'])
    talker = Node('talker', namespace=NS, context=context)
    est_pub = talker.create_publisher(TargetEstimate, 'rfid/estimate', 10)
    cmd_pub = talker.create_publisher(MotionCommand, 'cmd_motion', 10)
    latched = talker.create_publisher(String, 'latched', QoSProfile(
        depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    lossy = talker.create_publisher(String, 'lossy', QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    ignored = talker.create_publisher(String, 'ignored', 10)
    latched.publish(String(data='before the recorder subscribed'))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(rec)
    executor.add_node(talker)
    pubs = (est_pub, cmd_pub, latched, lossy)
    try:
        assert spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs), 20.0)
        assert ignored.get_subscription_count() == 0
        assert rec.topics[f'{NS}/rfid/estimate'] == 'rfid_interfaces/msg/TargetEstimate'
        sent = []
        for k in range(5):
            est = TargetEstimate(scan_id=k, found=True, range=1.0 + k, bearing=-0.5,
                                 range_stddev=0.2, bearing_stddev=0.1, method='fused',
                                 code=[True] * 12)
            cmd = MotionCommand(mode=MotionCommand.MOVE, heading=0.1 * k, distance=0.5,
                                duration=10.0, scan_id=k)
            est_pub.publish(est)
            cmd_pub.publish(cmd)
            ignored.publish(String(data='no'))
            sent.append((est, cmd))
        lossy.publish(String(data='best effort'))

        def counts():
            return rec.writer.counts

        assert spin_until(executor, lambda: counts().get(f'{NS}/rfid/estimate') == 5
                          and counts().get(f'{NS}/cmd_motion') == 5
                          and counts().get(f'{NS}/latched') == 1
                          and counts().get(f'{NS}/lossy') == 1, 20.0), counts()
        rec.on_shutdown()
        assert rec.writer.closed
        rec.on_shutdown()  # twice is harmless
    finally:
        executor.shutdown()
        talker.destroy_node()
        rec.destroy_node()

    msgs = [m for m in read_messages(bag) if m.topic.startswith(NS)]
    estimates = [m.msg for m in msgs if m.topic == f'{NS}/rfid/estimate']
    commands = [m.msg for m in msgs if m.topic == f'{NS}/cmd_motion']
    assert [e.scan_id for e in estimates] == [0, 1, 2, 3, 4]
    assert [e.range for e in estimates] == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert all(list(e.code) == [True] * 12 and e.method == 'fused' for e in estimates)
    assert [c.heading for c in commands] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert [m.msg.data for m in msgs if m.topic == f'{NS}/latched'] == [
        'before the recorder subscribed']
    assert not any(m.topic == f'{NS}/ignored' for m in msgs)
    stamps = [m.stamp_ns for m in msgs]
    assert stamps == sorted(stamps) and stamps[0] > 0
    assert (bag / 'metadata.yaml').read_text().count('target_x') == 1


def test_recorder_refuses_bad_parameters(context, tmp_path):
    with pytest.raises(ParameterError):
        _recorder(context, tmp_path / 'a', storage='rosbag1')
    with pytest.raises(ParameterError):
        _recorder(context, tmp_path / 'b', metadata='novalue')
    (tmp_path / 'exists').mkdir()
    with pytest.raises(ValueError, match='cannot open the bag'):
        _recorder(context, tmp_path / 'exists')
    assert parse_metadata(' a=1, ,b = x=y ') == {'a': '1', 'b': 'x=y'}


def test_message_classes_are_found_by_type_name():
    from rfid_bringup.bag_recorder import message_class
    assert message_class('std_msgs/msg/String') is String
    assert message_class('rfid_interfaces/msg/MotionCommand') is MotionCommand
    for bad in ('std_msgs/srv/String', 'nonsense', 'std_msgs/msg/1x'):
        with pytest.raises(ValueError):
            message_class(bad)
    with pytest.raises(ImportError):
        message_class('no_such_pkg/msg/X')
    with pytest.raises(AttributeError):
        message_class('std_msgs/msg/NoSuchMessage')


def test_recorder_counts_what_it_cannot_record(context, tmp_path, monkeypatch):
    from std_msgs.msg import Bool, Float64

    import rfid_bringup.bag_recorder as mod

    ns = '/t_bagrec_bad'
    real_class = mod.message_class

    def message_class(msgtype):
        if msgtype == 'std_msgs/msg/Float64':
            raise ImportError('not built')
        return real_class(msgtype)

    monkeypatch.setattr(mod, 'message_class', message_class)
    rec = BagRecorder(context=context, namespace=ns, parameter_overrides=[
        Parameter('output', value=str(tmp_path / 'bag')), Parameter('use_sim_time', value=True),
        Parameter('discovery_period', value=0.05)])
    real_add = rec.writer.add_topic
    monkeypatch.setattr(rec.writer, 'add_topic',
                        lambda t, mt, *qos: mt != 'std_msgs/msg/Bool' and real_add(t, mt, *qos))
    talker = Node('talker', namespace=ns, context=context)
    talker.create_publisher(Float64, 'no_class', 10)
    talker.create_publisher(Bool, 'no_definition', 10)
    early = talker.create_publisher(String, 'early', 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(rec)
    executor.add_node(talker)
    c = rec.health.counters
    try:
        assert spin_until(executor, lambda: c['unknown_type'] == 2
                          and early.get_subscription_count() == 1, 20.0), c
        assert f'{ns}/no_class' not in rec.topics and f'{ns}/no_definition' not in rec.topics
        # use_sim_time and no /clock yet: nothing can be stamped.
        early.publish(String(data='too early'))
        assert spin_until(executor, lambda: c['before_clock'] == 1, 20.0), c
        rec.set_parameters([Parameter('use_sim_time', value=False)])
        rec._on_message(f'{ns}/early', 'not bytes')
        assert c['not_raw'] == 1

        def broken(*_):
            raise OSError('disk full')

        monkeypatch.setattr(rec.writer, 'write', broken)
        rec._on_message(f'{ns}/early', b'\x00\x01\x00\x00')
        assert c['write_failed'] == 1 and rec.writer.counts.get(f'{ns}/early', 0) == 0
        # The first write the disk refuses stops the recording, at ERROR.
        assert rec._status()[0] == ERROR and 'disk full' in rec._status()[1]
        rec._on_message(f'{ns}/early', b'\x00\x01\x00\x00')
        assert c['write_failed'] == 1 and rec._lost == 2
        rec.close()
        assert rec._status()[0] == ERROR  # closed, and still said why it stopped
        rec._on_message(f'{ns}/early', b'')
        rec.discover()
        assert c['not_raw'] == 1 and not rec._subs
    finally:
        executor.shutdown()
        talker.destroy_node()
        rec.destroy_node()


def test_recorder_is_ready_only_once_every_expected_topic_is_recorded(context, tmp_path):
    from std_msgs.msg import Bool
    ns = '/t_bagrec_ready'
    rec = _recorder(context, tmp_path / 'bag', namespace=ns, expect=[f'{ns}/a', f'{ns}/b'])
    talker = Node('talker', namespace=ns, context=context)
    got: list[bool] = []
    talker.create_subscription(Bool, f'{ns}/bag_recorder/ready', lambda m: got.append(m.data),
                               QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(rec)
    executor.add_node(talker)
    try:
        a = talker.create_publisher(String, 'a', 10)
        assert spin_until(executor, lambda: a.get_subscription_count() == 1, 20.0)
        assert not rec.ready and rec.waiting_for() == [f'{ns}/b'] and not got
        assert 'waiting for' in rec._status()[1]
        b = talker.create_publisher(String, 'b', QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        assert spin_until(executor, lambda: got == [True], 20.0)
        assert rec.ready and b.get_subscription_count() == 1
    finally:
        executor.shutdown()
        talker.destroy_node()
        rec.destroy_node()


def test_a_topic_subscribed_before_its_latched_publisher_keeps_every_message_once(context,
                                                                                tmp_path):
    ns = '/t_bagrec_late'
    bag = tmp_path / 'bag'
    rec = _recorder(context, bag, namespace=ns)
    talker = Node('talker', namespace=ns, context=context)
    # Only a listener at first: the recorder subscribes (volatile) with no publisher to ask.
    talker.create_subscription(String, 'reads', lambda _: None, 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(rec)
    executor.add_node(talker)
    try:
        assert spin_until(executor, lambda: f'{ns}/reads' in rec.topics, 20.0)
        pub = talker.create_publisher(String, 'reads', QoSProfile(
            depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        # Published at once: some (or all) before the recorder matched this publisher.
        for k in range(20):
            pub.publish(String(data=f'read {k}'))
        assert spin_until(executor, lambda: rec.writer.counts.get(f'{ns}/reads') == 20
                          and f'{ns}/reads' in rec._latched, 20.0), rec.writer.counts
        # Nothing written twice, whatever arrived both ways.
        assert not spin_until(executor, lambda: rec.writer.counts[f'{ns}/reads'] > 20, 1.0)
        rec.close()
    finally:
        executor.shutdown()
        talker.destroy_node()
        rec.destroy_node()
    got = [m.msg.data for m in read_messages(bag, [f'{ns}/reads'])]
    assert got == [f'read {k}' for k in range(20)]


def test_a_latched_history_longer_than_the_queue_is_recorded_whole(context, tmp_path):
    # Discovery does not carry a publisher's depth (the graph reports 0), so the recorder
    # cannot size its queue to the history replayed on matching: the whole replay, 300
    # messages in one burst into a queue of 10, must still reach the bag.
    ns = '/t_bagrec_history'
    bag = tmp_path / 'bag'
    talker = Node('talker', namespace=ns, context=context)
    pub = talker.create_publisher(String, 'reads', QoSProfile(
        depth=2000, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    for k in range(300):
        pub.publish(String(data=f'read {k}'))
    rec = _recorder(context, bag, namespace=ns, queue_depth=10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(rec)
    executor.add_node(talker)
    try:
        assert spin_until(executor, lambda: rec.writer.counts.get(f'{ns}/reads', 0) >= 300,
                          20.0), rec.writer.counts
        rec.close()
    finally:
        executor.shutdown()
        talker.destroy_node()
        rec.destroy_node()
    got = [m.msg.data for m in read_messages(bag, [f'{ns}/reads'])]
    assert got == [f'read {k}' for k in range(300)]


def test_a_full_disk_stops_the_recording_at_error_and_keeps_what_was_written(context,
                                                                             tmp_path):
    ns = '/t_bagrec_full'
    bag = tmp_path / 'bag'
    rec = _recorder(context, bag, namespace=ns, flush_period=60.0)
    talker = Node('talker', namespace=ns, context=context)
    pub = talker.create_publisher(String, 'chatter', 10)
    statuses = []
    talker.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: statuses.extend(s for s in m.status if 'recorder' in s.name), 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(rec)
    executor.add_node(talker)
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() == 1, 20.0)
        for k in range(5):
            pub.publish(String(data=f'kept {k}'))
        assert spin_until(executor, lambda: rec.writer.counts.get(f'{ns}/chatter') == 5, 20.0)
        rec.flush()
        # From here on the disk is full: the kernel's own ENOSPC (/dev/full), not a mock.
        storage = rec.writer._writer.storage
        storage.bio.close()
        storage.bio = open('/dev/full', 'wb')  # the writer closes it
        for k in range(5):
            pub.publish(String(data=f'lost {k}'))
        assert spin_until(executor, lambda: rec.writer.counts.get(f'{ns}/chatter') == 10, 20.0)
        rec.flush()
        level, message = rec._status()
        assert level == ERROR and 'No space left on device' in message, message
        assert spin_until(executor, lambda: any(s.level == ERROR for s in statuses), 20.0)
        assert not rec.ready or rec.health.counters['write_failed'] == 1
        pub.publish(String(data='after the failure'))
        assert spin_until(executor, lambda: rec._lost == 1, 20.0)
        rec.close()  # no exception: the bag is finished at its last flush
    finally:
        executor.shutdown()
        talker.destroy_node()
        rec.destroy_node()
    assert [m.msg.data for m in read_messages(bag, [f'{ns}/chatter'])] == [
        f'kept {k}' for k in range(5)]


def test_repeated_identical_messages_on_a_topic_first_seen_without_publishers_are_all_kept(
        context, tmp_path):
    # /cmd_vel in the demo: subscribed before the executor published, then a run of
    # identical zero Twists. Each is a message sent, none a replay.
    from geometry_msgs.msg import Twist
    ns = '/t_bagrec_same'
    bag = tmp_path / 'bag'
    rec = _recorder(context, bag, namespace=ns)
    talker = Node('talker', namespace=ns, context=context)
    talker.create_subscription(Twist, 'cmd_vel', lambda _: None, 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(rec)
    executor.add_node(talker)
    try:
        assert spin_until(executor, lambda: f'{ns}/cmd_vel' in rec.topics, 20.0)
        assert f'{ns}/cmd_vel' in rec._seen  # the dedupe is on for this topic
        pub = talker.create_publisher(Twist, 'cmd_vel', 10)
        assert spin_until(executor, lambda: pub.get_subscription_count() == 2, 20.0)
        for _ in range(30):
            pub.publish(Twist())
            executor.spin_once(timeout_sec=0.01)
        assert spin_until(executor, lambda: rec.writer.counts.get(f'{ns}/cmd_vel') == 30,
                          20.0), rec.writer.counts
        rec.close()
    finally:
        executor.shutdown()
        talker.destroy_node()
        rec.destroy_node()
    assert len(list(read_messages(bag, [f'{ns}/cmd_vel']))) == 30


def test_a_recorder_killed_leaves_a_bag_readable_up_to_its_last_flush(tmp_path):
    import os
    import signal
    import subprocess
    import time

    import rclpy

    from rfid_bringup.bringup import resolve_executable

    ns = '/t_bagrec_kill'
    bag = tmp_path / 'bag'
    exe = resolve_executable('rfid_bringup', 'bag_recorder')
    proc = subprocess.Popen(
        [str(exe), '--ros-args', '-r', f'__ns:={ns}', '-p', f'output:={bag}',
         '-p', 'flush_period:=0.1', '-p', 'discovery_period:=0.05', '-p', 'metadata:=run=7'],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node('talker', namespace=ns, context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    pub = node.create_publisher(String, 'chatter', 10)

    def on_disk() -> int:
        try:
            return len(list(read_messages(bag, [f'{ns}/chatter'])))
        except Exception:  # not created yet
            return 0

    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() == 1, 60.0)
        for k in range(40):
            pub.publish(String(data=f'm {k}'))
        # Bounded wait for the recorder's flush, then no goodbye at all.
        deadline = time.monotonic() + 30.0
        while on_disk() < 40 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stderr.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    got = [m.msg.data for m in read_messages(bag, [f'{ns}/chatter'])]
    assert got == [f'm {k}' for k in range(40)]
    assert bag_metadata(bag) == {'run': '7'}
