"""Bags of a run: written with the project's typestore, read back unchanged (ROS-free)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.bag import bag_metadata, BagWriter, ensure_type, make_typestore, read_messages
from rfid_core.kinematics import Pose2D
from rfid_core.run_data import (
    MOVE,
    OUTCOME_ARRIVED,
    OUTCOME_NONE,
    OUTCOME_SHUTDOWN,
    read_run,
    STOP,
)

EST = 'rfid_interfaces/msg/TargetEstimate'
CMD = 'rfid_interfaces/msg/MotionCommand'
READ = 'rfid_interfaces/msg/RfidRead'
POSE = 'geometry_msgs/msg/PoseStamped'
ODOM = 'nav_msgs/msg/Odometry'
PATH = 'nav_msgs/msg/Path'
STRING = 'std_msgs/msg/String'


class Msgs:
    """Typestore messages of the run's topics."""

    def __init__(self, store) -> None:
        self.store = store
        self.t = store.types

    def header(self, t: float, frame: str = 'base_link'):
        sec = int(t)
        stamp = self.t['builtin_interfaces/msg/Time'](sec=sec, nanosec=int((t - sec) * 1e9))
        return self.t['std_msgs/msg/Header'](stamp=stamp, frame_id=frame)

    def pose(self, x: float, y: float, yaw: float):
        t = self.t
        return t['geometry_msgs/msg/Pose'](
            position=t['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
            orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                          w=math.cos(yaw / 2)))

    def truth(self, t: float, x: float, y: float, yaw: float):
        return self.t[POSE](header=self.header(t, 'world'), pose=self.pose(x, y, yaw))

    def estimate(self, t: float, scan_id: int, r: float, b: float, found: bool = True):
        return self.t[EST](
            header=self.header(t), scan_start=self.header(t - 1.0).stamp, scan_id=scan_id,
            found=found, range=r, bearing=b, range_stddev=0.2, bearing_stddev=0.1,
            range_lower=max(0.0, r - 0.4),
            position=self.t['geometry_msgs/msg/Point'](x=r * math.cos(b), y=r * math.sin(b),
                                                       z=0.0),
            code=np.array([True, False] * 6, dtype=bool), cell=3, exact=True, method='fused',
            range_scale=math.nan, range_scale_stddev=math.nan)

    def command(self, t: float, scan_id: int, heading: float, distance: float,
                mode: int = MOVE, reason: str = '', outcome: int = OUTCOME_NONE):
        return self.t[CMD](header=self.header(t), mode=mode, outcome=outcome, heading=heading,
                           distance=distance, duration=10.0, next_heading=0.1,
                           next_distance=distance / 2, cost=1.5, scan_id=scan_id,
                           reason=reason)

    def odom(self, t: float):
        t_ = self.t
        v = t_['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
        return t_[ODOM](
            header=self.header(t, 'odom'), child_frame_id='base_link',
            pose=t_['geometry_msgs/msg/PoseWithCovariance'](pose=self.pose(0.0, 0.0, 0.0),
                                                            covariance=np.zeros(36)),
            twist=t_['geometry_msgs/msg/TwistWithCovariance'](
                twist=t_['geometry_msgs/msg/Twist'](linear=v, angular=v),
                covariance=np.zeros(36)))

    def plan(self, t: float, poses):
        return self.t[PATH](header=self.header(t), poses=[
            self.t[POSE](header=self.header(t), pose=self.pose(*p)) for p in poses])

    def read(self, t: float, scan_id: int, index: int):
        return self.t[READ](header=self.header(t), scan_id=scan_id, index=index, count=12,
                            intensity_db=3.0, angle=0.0, status=0, found=True, epc='E2',
                            rssi=math.nan, error='', reported=3, antenna_port=2,
                            tx_power_dbm=21.25, phase=math.nan, channel=0,
                            frequency_hz=math.nan, doppler_hz=math.nan,
                            reader_stamp=self.header(t).stamp)


@pytest.fixture(scope='module')
def store():
    return make_typestore()


def test_the_typestore_knows_the_project_and_standard_types(store):
    for msgtype in (EST, CMD, READ, POSE, ODOM, PATH, STRING):
        assert ensure_type(store, msgtype), msgtype
    assert not ensure_type(store, 'no_such_pkg/msg/Nothing')
    assert not ensure_type(store, 'nopackage')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip_keeps_messages_order_and_stamps(tmp_path, store, storage):
    m = Msgs(store)
    written = [
        ('/rfid/reads', READ, m.read(1.5, 7, 0)),
        ('/chatter', STRING, store.types[STRING](data='hello')),
        ('/rfid/estimate', EST, m.estimate(2.0, 7, 1.9, -0.9)),
        ('/cmd_motion', CMD, m.command(2.1, 7, -0.9, 0.7)),
        ('/chatter', STRING, store.types[STRING](data='world')),
    ]
    stamps = [1_500_000_000, 1_600_000_001, 2_000_000_000, 2_100_000_000, 2_100_000_005]
    bag = tmp_path / 'bag'
    with BagWriter(bag, storage, store, metadata={'target_x': '1.2'}) as w:
        for (topic, msgtype, msg), stamp in zip(written, stamps, strict=True):
            w.write_message(topic, stamp, msg, msgtype)
        assert w.counts == {'/rfid/reads': 1, '/chatter': 2, '/rfid/estimate': 1,
                            '/cmd_motion': 1}
    assert w.closed
    w.close()  # twice is fine
    back = list(read_messages(bag))
    assert [(b.topic, b.msgtype, b.stamp_ns) for b in back] == [
        (t, mt, s) for (t, mt, _), s in zip(written, stamps, strict=True)]
    for b, (_, msgtype, msg) in zip(back, written, strict=True):
        assert store.serialize_cdr(b.msg, msgtype) == store.serialize_cdr(msg, msgtype)
    assert [b.msg.data for b in read_messages(bag, ['chatter'])] == ['hello', 'world']
    assert bag_metadata(bag) == {'target_x': '1.2'}


def test_reads_recorded_before_the_reader_fields_are_read_with_the_bags_own_schema(
        tmp_path, store):
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores

    # RfidRead as it was before the reader fields: its definition up to them.
    text = (bag_msg_dir() / 'RfidRead.msg').read_text()
    old_text = text[:text.index('# --- What a reader reports')]
    old = get_typestore(Stores.ROS2_JAZZY)
    old.register(get_types_from_msg(old_text, READ))
    m = Msgs(old)
    msg = m.t[READ](header=m.header(1.5), scan_id=7, index=3, count=12, intensity_db=3.0,
                    angle=0.0, status=0, found=True, epc='E2', rssi=-60.0, error='')
    bag = tmp_path / 'old'
    with BagWriter(bag, 'mcap', old) as w:
        w.write_message('/rfid/reads', 1_500_000_000, msg, READ)
    (back,) = list(read_messages(bag, store=store))
    assert (back.msg.scan_id, back.msg.index, back.msg.epc, back.msg.rssi) == (7, 3, 'E2', -60.0)


def bag_msg_dir():
    from pathlib import Path

    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('rfid_interfaces')) / 'msg'


def test_the_mcap_file_carries_the_schemas(tmp_path, store):
    m = Msgs(store)
    with BagWriter(tmp_path / 'bag', store=store) as w:
        w.write_message('/rfid/estimate', 1, m.estimate(1.0, 1, 1.0, 0.0), EST)
    (mcap,) = (tmp_path / 'bag').glob('*.mcap')
    data = mcap.read_bytes()
    assert data.startswith(b'\x89MCAP0\r\n')
    assert b'rfid_interfaces/msg/TargetEstimate' in data
    assert b'float64 range_stddev' in data and b'MSG: geometry_msgs/Point' in data


def test_writer_refuses_what_it_cannot_write(tmp_path, store):
    with pytest.raises(ValueError):
        BagWriter(tmp_path / 'a', storage='rosbag1', store=store)
    with BagWriter(tmp_path / 'b', store=store) as w:
        assert not w.add_topic('/x', 'no_such_pkg/msg/Nothing')
        assert w.add_topic('/s', STRING) and w.add_topic('/s', STRING)
        assert not w.add_topic('/s', EST)
        with pytest.raises(ValueError):
            w.write_message('/y', 1, None, 'no_such_pkg/msg/Nothing')
    with pytest.raises(ValueError):
        w.write('/s', 1, b'')
    from rosbags.rosbag2 import WriterError
    with pytest.raises(WriterError, match='exists already'):
        BagWriter(tmp_path / 'b', store=store)  # never overwrites a bag


def write_run_bag(path, store, target=(1.2, -1.5), metadata=True, junk=False):
    """A small recorded approach: two windows, then arrival. Returns the bag's path."""
    m = Msgs(store)
    meta = {'target_x': str(target[0]), 'target_y': str(target[1]), 'eps': '0.3'} \
        if metadata else {}
    with BagWriter(path, store=store, metadata=meta) as w:
        def put(topic, msgtype, t, msg):
            w.write_message(topic, int(t * 1e9), msg, msgtype)

        pose = Pose2D()
        put('/ground_truth/pose', POSE, 1.0, m.truth(1.0, 0.0, 0.0, 0.0))
        put('/odom', ODOM, 1.0, m.odom(1.0))
        t = 2.0
        for scan, (h, d) in enumerate([(-0.9, 0.8), (-0.1, 0.9)], start=1):
            x, y = pose.to_local(*target)
            put('/rfid/estimate', EST, t, m.estimate(t, scan, math.hypot(x, y),
                                                     math.atan2(y, x)))
            put('/cmd_motion', CMD, t + 0.01, m.command(t, scan, h, d))
            put('/rfid/plan', PATH, t + 0.01, m.plan(t, [(0.0, 0.0, 0.0), (0.5, 0.0, h)]))
            pose = pose.compose_motion(h, d)
            put('/ground_truth/pose', POSE, t + 5.0, m.truth(t + 5.0, pose.x, pose.y,
                                                               pose.yaw))
            t += 10.0
        if junk:
            put('/ground_truth/pose', POSE, t, m.truth(t, math.nan, 0.0, 0.0))
            put('/rfid/plan', PATH, t, m.plan(t, []))
            put('/cmd_motion', CMD, t, m.command(t, 9, 0.0, 0.0, mode=7))
        put('/rfid/estimate', EST, t, m.estimate(t, 3, 0.1, 0.0))
        put('/cmd_motion', CMD, t + 0.01, m.command(t, 3, 0.0, 0.0, STOP, 'arrived',
                                                         OUTCOME_ARRIVED))
        put('/cmd_motion', CMD, t + 1.0, m.command(t, 3, 0.0, 0.0, STOP,
                                                        'planner shutdown', OUTCOME_SHUTDOWN))
        # After the approach ended: not part of it.
        put('/ground_truth/pose', POSE, t + 2.0, m.truth(t + 2.0, 5.0, 5.0, 0.0))
    return path


def test_read_run_returns_the_run_as_data(tmp_path, store):
    data = read_run(write_run_bag(tmp_path / 'bag', store, junk=True))
    assert data.target == (1.2, -1.5) and data.eps == 0.3
    assert len(data.estimates) == 3 and [e.scan_id for e in data.estimates] == [1, 2, 3]
    assert len(data.moves) == 2 and [c.reason for c in data.commands if c.mode == STOP] == [
        'arrived', 'planner shutdown']
    assert len(data.plans) == 1 + 1 and len(data.truth) == 4 and len(data.odom) == 1
    assert data.dropped == 3  # the NaN pose, the empty plan, the unknown mode
    assert data.estimates[0].range == pytest.approx(math.hypot(1.2, 1.5))
    assert data.truth_at(6.9).t == 1.0
    assert data.truth_at(7.0).t == 7.0 and data.truth_at(0.0).t == 1.0
    # the plan's second pose, the base at (1, 0) facing +y when it was planned
    x, y, _ = data.plans[0].poses[1]
    assert Pose2D(1.0, 0.0, math.pi / 2).to_world(x, y) == pytest.approx((1.0, 0.5))


def test_read_run_without_metadata_has_no_target(tmp_path, store):
    data = read_run(write_run_bag(tmp_path / 'bag', store, metadata=False))
    assert data.target is None and data.eps == 0.30
    assert bag_metadata(tmp_path / 'nothing') == {}


def test_a_bag_never_closed_is_read_up_to_its_last_whole_chunk(tmp_path, store):
    # A writer killed mid-write: two flushed chunks, a third cut short, no summary.
    from rfid_core.bag import mcap_finished, recover_bag
    S = store.types[STRING]
    bag = tmp_path / 'bag'
    w = BagWriter(bag, store=store, metadata={'run': '3'})
    for chunk in range(3):
        for k in range(5):
            w.write_message('/chatter', 1000 * chunk + k + 1, S(data=f'{chunk}.{k}'), STRING)
        w.flush()
    (mcap,) = bag.glob('*.mcap')
    mcap.write_bytes(mcap.read_bytes()[:-7])
    assert not mcap_finished(bag)
    want = [f'{c}.{k}' for c in range(2) for k in range(5)]
    assert [m.msg.data for m in read_messages(bag)] == want
    assert not mcap_finished(bag)  # read from a copy: the bag is left as it was
    assert recover_bag(bag) == 10 and mcap_finished(bag)
    assert [m.msg.data for m in read_messages(bag)] == want
    assert bag_metadata(bag) == {'run': '3'}
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:  # what ros2 bag and Foxglove read
        assert reader.message_count == 10
