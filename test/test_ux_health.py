"""/diagnostics that tell the state now: levels from problems within a recent window (counters
stay as values), a hardware_id that names the device, and one clock (sim time) for all."""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray
from hypothesis import given, settings
from hypothesis import strategies as st
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rfid_core.recent_problems import OK, RecentProblems, WARN
from rfid_ros import health as health_mod
from rfid_ros.health import Health
from rfid_ros.testing import spin_until

# --- the core, without rclpy --------------------------------------------------------------


def test_a_problem_warns_within_the_window_only():
    r = RecentProblems(window=10.0)
    r.note('dropped', 100.0)
    assert r.summary(100.0, OK, 'fine').level == WARN
    s = r.summary(109.9, OK, 'fine')
    assert s.level == WARN and s.recent == {'dropped': 1} and 'dropped x1' in s.message
    later = r.summary(110.1, OK, 'fine')
    assert later.level == OK and later.message == 'fine' and later.recent == {}


def test_each_counter_has_its_own_times():
    r = RecentProblems(window=5.0)
    r.note('a', 0.0)
    r.note('b', 4.0)
    r.note('b', 6.0)
    assert r.recent(6.0) == {'b': 2}
    assert r.recent(9.5) == {'b': 1}


def test_the_node_level_is_kept_when_it_is_worse_or_nothing_is_recent():
    r = RecentProblems(window=5.0)
    r.note('a', 1.0)
    s = r.summary(2.0, 2, 'reader not connected')
    assert (s.level, s.message) == (2, 'reader not connected')
    assert r.summary(2.0, WARN, 'holding').message == 'holding'


def test_a_flood_is_kept_bounded():
    r = RecentProblems(window=5.0, keep=10)
    for k in range(1000):
        r.note('flood', 1.0 + k * 1e-3)
    assert r.recent(2.0) == {'flood': 10}


def test_a_clock_that_jumps_back_forgets_problems_from_its_future():
    r = RecentProblems(window=5.0)
    r.note('a', 1000.0)
    assert r.summary(1.0, OK, 'fine').level == OK


@pytest.mark.parametrize('window', [0.0, -1.0, math.nan, math.inf, True, '5'])
def test_a_bad_window_is_refused(window):
    with pytest.raises(ValueError, match='window'):
        RecentProblems(window)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from('abc'),
                          st.floats(allow_nan=True, allow_infinity=True)), max_size=40),
       st.floats(allow_nan=True, allow_infinity=True))
def test_any_times_give_a_level_and_counts_in_the_window(events, now):
    r = RecentProblems(window=3.0)
    for counter, t in events:
        r.note(counter, t)
    s = r.summary(now, OK, 'fine')
    expected: dict[str, int] = {}
    if math.isfinite(now):
        for counter, t in events:
            if math.isfinite(t) and 0.0 <= now - t <= 3.0:
                expected[counter] = expected.get(counter, 0) + 1
    assert s.recent == expected
    assert s.level == (WARN if s.recent else OK)


# --- the ROS helper -------------------------------------------------------------------------


class _Clock:
    def __init__(self, t: float) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def test_health_warns_while_recent_and_keeps_the_counters(context):
    node = Node('h_node', context=context, namespace='/t_uxh')
    clock = _Clock(50.0)
    try:
        h = Health(node, 'thing', 'dev', window=2.0, now=clock)
        h.problem('dropped', 'a bad input')
        st_now = h.status()
        assert st_now.level == health_mod.WARN and 'dropped x1' in st_now.message
        clock.t = 53.0
        later = h.status()
        values = {kv.key: kv.value for kv in later.values}
        assert later.level == health_mod.OK and later.message == 'ok'
        assert values['count.dropped'] == '1' and 'recent.dropped' not in values
        assert values['last_problem'] == 'a bad input' and values['window'] == '2'
    finally:
        node.destroy_node()


def test_hardware_id_can_be_set_later_or_asked_at_each_report(context):
    node = Node('h_hw', context=context, namespace='/t_uxh')
    try:
        h = Health(node, 'thing')
        assert h.status().hardware_id == ''
        h.set_hardware_id('/dev/ttyUSB0 (M100 26dBm V1.0)')
        assert h.status().hardware_id == '/dev/ttyUSB0 (M100 26dBm V1.0)'
        name = ['a']
        h.set_hardware_id(lambda: name[0])
        name[0] = 'b'
        assert h.status().hardware_id == 'b'

        def broken() -> str:
            raise OSError('port gone')

        h.set_hardware_id(broken)
        assert 'port gone' in h.status().hardware_id
    finally:
        node.destroy_node()


def _diagnostics(context, node, name: str, count: int = 2) -> list:
    listener = Node('diag_listener', context=context)
    got: list = []
    listener.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: got.extend((m.header.stamp, s) for s in m.status if s.name == name), 50)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(listener)
    try:
        assert spin_until(executor, lambda: len(got) >= count, 20.0), got
    finally:
        executor.shutdown()
        listener.destroy_node()
    return got


def test_wmr_sim_stamps_its_diagnostics_in_sim_time_and_names_its_device(context):
    from wmr_sim.wmr_sim_node import WmrSimNode
    sim = WmrSimNode(context=context, namespace='/t_uxh_sim', parameter_overrides=[
        Parameter('real_time_factor', value=5.0)])
    try:
        got = _diagnostics(context, sim, 't_uxh_sim/wmr_sim: base')
        for stamp, status in got:
            t = stamp.sec + stamp.nanosec * 1e-9
            # Sim time starts near 1 s; wall time would be ~1.8e9 s.
            assert 0.0 < t <= sim.sim_time + 1e-6, t
            assert status.hardware_id.startswith('simulated diff-drive base (wheels 0.5 m/s')
    finally:
        sim.destroy_node()


def test_simulated_reader_names_its_tag_and_truth(context):
    from rfid_reader_driver.reader_node import ReaderNode
    node = ReaderNode(context=context, namespace='/t_uxh_rd', parameter_overrides=[
        Parameter('backend', value='sim'), Parameter('tag_x', value=1.5),
        Parameter('tag_y', value=-0.5)])
    try:
        hw = node.health.status().hardware_id
        assert hw.startswith('simulated reader (truth ') and '1.50, -0.50 m' in hw
        assert node.params['tag_epc'] in hw
    finally:
        node.destroy_node()


def test_localizer_warns_on_a_dropped_read_only_while_it_is_recent(context):
    from rosgraph_msgs.msg import Clock

    from rfid_interfaces.msg import RfidRead
    from rfid_localizer.localizer_node import LocalizerNode
    from rfid_ros.convert import stamp
    node = LocalizerNode(context=context, namespace='/t_uxh_loc', parameter_overrides=[
        Parameter('use_sim_time', value=True)])
    clock = Node('sim_clock', context=context)
    pub = clock.create_publisher(Clock, '/clock', 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(clock)

    def set_time(t: float) -> None:
        assert spin_until(executor, lambda: (
            pub.publish(Clock(clock=stamp(t))) or
            abs(node.get_clock().now().nanoseconds * 1e-9 - t) < 1e-6), 20.0)

    try:
        set_time(100.0)
        node.on_read(RfidRead(status=99))
        assert node.health.status().level == health_mod.WARN
        set_time(100.0 + health_mod.DEFAULT_WINDOW + 1.0)
        status = node.health.status()
        assert status.level == health_mod.OK
        assert {kv.key: kv.value for kv in status.values}['count.dropped.bad_status'] == '1'
        assert 'localizer on a grid of' in status.hardware_id
    finally:
        executor.shutdown()
        clock.destroy_node()
        node.destroy_node()


def test_planner_and_recorder_name_what_they_are(context, tmp_path):
    from rfid_bringup.bag_recorder import BagRecorder
    from rfid_mpc_planner.planner_node import PlannerNode
    planner = PlannerNode(context=context, namespace='/t_uxh_pl', parameter_overrides=[
        Parameter('mode', value='paper'), Parameter('alpha', value=0.25)])
    rec = BagRecorder(context=context, namespace='/t_uxh_pl', parameter_overrides=[
        Parameter('output', value=str(tmp_path / 'bag'))])
    try:
        assert planner.health.status().hardware_id.startswith('MPC planner (mode paper, '
                                                              'alpha 0.25')
        assert rec.health.status().hardware_id == f'mcap bag {tmp_path / "bag"}'
    finally:
        rec.destroy_node()
        planner.destroy_node()
