"""ScanSync: scans paired with the pose at their end, moved and repeated scans, bad stamps;
and fuzzed with events in any order."""

from __future__ import annotations

import math

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import ScanPlan
from rfid_localizer.assembler import Read
from rfid_localizer.scan_sync import MAX_WAITING, moved, ScanSync, SyncConfig, SyncOutput

PLAN = ScanPlan()
NOW = 1000.0


def scan_reads(scan_id: int, t: float, found=lambda k: k < 3) -> list[Read]:
    """The reads of one complete scan starting at ``t``, 10 ms apart."""
    order = PLAN.read_order()
    return [Read(scan_id, k, PLAN.n_reads, PLAN.intensities_db[order[k][0]],
                 PLAN.angles[order[k][1]], True, found(k), t + 0.01 * k)
            for k in range(PLAN.n_reads)]


def feed(sync: ScanSync, reads: list[Read], now: float):
    scans, problems = [], []
    for r in reads:
        out = sync.add_read(r, now)
        scans += out.scans
        problems += out.problems
    return scans, problems


def test_a_scan_waits_for_odometry_up_to_its_end_and_takes_that_pose():
    sync = ScanSync(PLAN)
    sync.add_odom(NOW - 1.0, Pose2D(1.0, 2.0, 0.5), NOW)
    scans, problems = feed(sync, scan_reads(1, NOW), NOW + 0.2)
    assert scans == [] and problems == [] and sync.waiting == 1
    out = sync.add_odom(NOW + 0.05, Pose2D(1.0, 2.0, 0.5), NOW + 0.2)  # not yet at its end
    assert out.scans == []
    out = sync.add_odom(NOW + 0.2, Pose2D(1.0, 2.0, 0.5), NOW + 0.25)
    ready, = out.scans
    assert ready.scan.scan_id == 1 and ready.pose == Pose2D(1.0, 2.0, 0.5)
    assert not ready.repeated
    assert ready.scan.start == NOW and ready.scan.end == pytest.approx(NOW + 0.11)
    np.testing.assert_array_equal(ready.scan.code,
                                  PLAN.code_from_reads([k < 3 for k in range(PLAN.n_reads)]))


@pytest.mark.parametrize('require_pose', [False, True])
def test_without_odometry_the_wait_ends_after_odom_wait(require_pose):
    sync = ScanSync(PLAN, SyncConfig(odom_wait=2.0, require_pose=require_pose))
    feed(sync, scan_reads(1, NOW), NOW + 0.2)
    assert sync.tick(NOW + 0.11 + 1.9).scans == []
    out = sync.tick(NOW + 0.11 + 2.1)
    assert sync.waiting == 0
    if require_pose:
        assert out.scans == [] and [p.counter for p in out.problems] == ['odom_lag']
    else:
        ready, = out.scans
        assert ready.pose is None and out.problems == []


def _base_pointed(sync: ScanSync, scan_id: int, t: float, end_yaw: float, x: float = 0.0):
    """A scan the reader pointed by turning the robot from heading 0: each read made at its
    angle's heading, the last one once the robot turned back, to ``end_yaw`` (and ``x``)."""
    order = PLAN.read_order()
    reads = scan_reads(scan_id, t)
    for k, r in enumerate(reads):
        pose = Pose2D(0.0, 0.0, PLAN.angles[order[k][1]]) if k < len(reads) - 1 \
            else Pose2D(x, 0.0, end_yaw)
        sync.add_odom(r.stamp - 0.001, pose, t)
    feed(sync, reads, t + 0.3)
    return sync.add_odom(t + 0.5, Pose2D(x, 0.0, end_yaw), t + 0.5)


def test_a_base_pointed_scan_is_kept_when_it_ends_at_its_frames_heading():
    # Without turning_scans, the reader's own turns drop every such scan.
    out = _base_pointed(ScanSync(PLAN), 1, NOW, 0.0)
    assert [p.counter for p in out.problems] == ['moving_scans']
    sync = ScanSync(PLAN, SyncConfig(turning_scans=True, turn_tolerance=0.03))
    out = _base_pointed(sync, 1, NOW, 0.05)  # back within the reader's two tolerances
    assert [s.scan.scan_id for s in out.scans] == [1] and out.problems == []
    out = _base_pointed(sync, 2, NOW + 1.0, 0.07)  # left turned: not the scan's frame
    assert [p.counter for p in out.problems] == ['moving_scans']
    out = _base_pointed(sync, 3, NOW + 2.0, 0.0, x=0.05)  # and it drove
    assert [p.counter for p in out.problems] == ['moving_scans']
    with pytest.raises(ValueError):
        SyncConfig(turning_scans=True, turn_tolerance=math.nan)


def test_a_scan_the_robot_moved_through_is_dropped():
    sync = ScanSync(PLAN)
    sync.add_odom(NOW - 0.1, Pose2D(), NOW)
    feed(sync, scan_reads(1, NOW), NOW)
    sync.add_odom(NOW + 0.05, Pose2D(0.1, 0.0, 0.0), NOW + 0.2)  # during the scan
    out = sync.add_odom(NOW + 0.5, Pose2D(0.1, 0.0, 0.0), NOW + 0.5)
    assert out.scans == [] and [p.counter for p in out.problems] == ['moving_scans']
    # a turn on the spot is a move too; a still robot's scan passes
    sync.add_odom(NOW + 1.0, Pose2D(0.1, 0.0, 0.0), NOW + 1.0)
    feed(sync, scan_reads(2, NOW + 1.1), NOW + 1.3)
    out = sync.add_odom(NOW + 1.5, Pose2D(0.1, 0.0, 0.0), NOW + 1.5)
    assert [s.scan.scan_id for s in out.scans] == [2]
    assert moved(Pose2D(), Pose2D(0.0, 0.0, 0.01)) and not moved(Pose2D(), Pose2D(0.0, 0.0,
                                                                                   math.tau))


def test_the_same_code_from_the_same_pose_is_marked_repeated():
    sync = ScanSync(PLAN)
    sync.add_odom(NOW - 0.1, Pose2D(), NOW)
    released = []
    for i, found in enumerate([lambda k: k < 3, lambda k: k < 3, lambda k: k < 4,
                               lambda k: k < 4]):
        t = NOW + i
        feed(sync, scan_reads(i + 1, t, found), t + 0.2)
        released += sync.add_odom(t + 0.5, Pose2D(), t + 0.5).scans
    assert [s.repeated for s in released] == [False, True, False, True]
    assert sync.counters['repeated_scans'] == 2
    # a new pose with the same code is news
    sync.add_odom(NOW + 4.9, Pose2D(0.5, 0.0, 0.0), NOW + 4.9)
    feed(sync, scan_reads(9, NOW + 5.0, lambda k: k < 4), NOW + 5.2)
    ready, = sync.add_odom(NOW + 5.5, Pose2D(0.5, 0.0, 0.0), NOW + 5.5).scans
    assert not ready.repeated
    # after a reconfiguration nothing counts as seen
    sync.reconfigure(PLAN, SyncConfig())
    feed(sync, scan_reads(10, NOW + 6.0, lambda k: k < 4), NOW + 6.2)
    ready, = sync.add_odom(NOW + 6.5, Pose2D(0.5, 0.0, 0.0), NOW + 6.5).scans
    assert not ready.repeated


@pytest.mark.parametrize('stamp, counter', [(-1.0, 'dropped.before_epoch'),
                                            (-2.0**31, 'dropped.before_epoch'),
                                            (NOW + 5.1, 'dropped.future_stamp'),
                                            (2.0**31 - 1, 'dropped.future_stamp')])
def test_reads_stamped_before_1970_or_in_the_future_are_refused(stamp, counter):
    sync = ScanSync(PLAN)
    reads = scan_reads(1, NOW)
    bad = Read(**{**reads[4].__dict__, 'stamp': stamp})
    out = sync.add_read(bad, NOW)
    assert [p.counter for p in out.problems] == [counter]
    assert sync.assembler.open_scan is None
    # the scan it belonged to still completes from its sound reads
    sync.add_odom(NOW - 1.0, Pose2D(), NOW)
    sync.add_odom(NOW + 1.0, Pose2D(), NOW)
    scans, _ = feed(sync, reads, NOW + 0.2)
    assert [s.scan.scan_id for s in scans] == [1]


def test_a_clock_at_zero_refuses_no_future_but_still_bounds_the_wait():
    sync = ScanSync(PLAN, SyncConfig(odom_wait=1.0))
    feed(sync, scan_reads(1, 1e6), 0.0)  # the simulated clock has not started
    assert sync.waiting == 1
    out = sync.tick(1.5)  # 1 s after it completed, whatever its stamps say
    assert sync.waiting == 0 and len(out.scans) == 1


def test_odometry_stamped_in_the_future_does_not_freeze_the_history():
    sync = ScanSync(PLAN)
    sync.add_odom(NOW - 1.0, Pose2D(), NOW)
    out = sync.add_odom(NOW + 1e6, Pose2D(5.0, 5.0, 0.0), NOW)
    assert [p.counter for p in out.problems] == ['bad_odom']
    for stamp, pose in ((-1.0, Pose2D()), (math.nan, Pose2D()), (NOW, Pose2D(math.inf))):
        assert [p.counter for p in sync.add_odom(stamp, pose, NOW).problems] == ['bad_odom']
    sync.add_odom(NOW - 0.5, Pose2D(1.0, 0.0, 0.0), NOW)
    feed(sync, scan_reads(1, NOW), NOW + 0.2)
    ready, = sync.add_odom(NOW + 0.5, Pose2D(1.0, 0.0, 0.0), NOW + 0.5).scans
    assert ready.pose == Pose2D(1.0, 0.0, 0.0)
    out = sync.add_odom(NOW, Pose2D(), NOW + 0.6)
    assert [p.counter for p in out.problems] == ['odom_out_of_order']


def test_finish_decides_every_waiting_scan():
    sync = ScanSync(PLAN, SyncConfig(odom_wait=math.inf, require_pose=True,
                                     require_start_pose=True))
    sync.add_odom(NOW + 0.05, Pose2D(), NOW)  # after the first scan's start
    feed(sync, scan_reads(1, NOW), NOW + 0.2)
    feed(sync, scan_reads(2, NOW + 1.0), NOW + 1.2)
    assert sync.tick(NOW + 1e9).scans == [] and sync.waiting == 2  # no deadline offline
    out = sync.finish()
    assert out.scans == [] and sync.waiting == 0
    assert [p.counter for p in out.problems] == ['odom_lag', 'odom_lag']


def test_reads_the_assembler_refuses_are_problems_with_their_reason():
    sync = ScanSync(PLAN)
    reads = scan_reads(1, NOW)
    bad = Read(**{**reads[2].__dict__, 'angle': math.nan})
    out = sync.add_read(bad, NOW)
    assert [(p.counter, p.message) for p in out.problems] == [
        ('dropped_reads', 'dropped a read (non_finite)')]
    feed(sync, reads[:5], NOW)
    out = sync.add_read(scan_reads(2, NOW + 1.0)[0], NOW)
    assert [p.counter for p in out.problems] == ['incomplete_scans']
    assert sync.assembler.incomplete['superseded'] == 1


def test_waiting_scans_are_bounded():
    sync = ScanSync(PLAN, SyncConfig(odom_wait=math.inf))
    problems = []
    for i in range(MAX_WAITING + 3):
        problems += feed(sync, scan_reads(i + 1, 0.2 * i), NOW)[1]
    assert sync.waiting == MAX_WAITING
    assert [p.counter for p in problems] == ['odom_lag'] * 3


def test_a_new_scan_plan_forgets_the_scans_of_the_old_one():
    sync = ScanSync(PLAN)
    feed(sync, scan_reads(1, NOW), NOW)
    assert sync.waiting == 1
    sync.reconfigure(PLAN, SyncConfig(odom_wait=1.0))
    assert sync.waiting == 1
    other = ScanPlan(intensities_db=(3.0, 6.0), angles=(-0.5, 0.0, 0.5))
    sync.reconfigure(other, SyncConfig())
    assert sync.waiting == 0 and sync.assembler.plan == other


# --- fuzzing ----------------------------------------------------------------------------------

FUZZ = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SEC = 2.0 ** 31
hostile = st.one_of(st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, -SEC,
                                     SEC - 1, NOW + 1e6, NOW - 1e6, 1e308, -1e308]),
                    st.floats(-SEC, SEC), st.floats(NOW - 10.0, NOW + 10.0))
near = st.floats(NOW - 10.0, NOW + 10.0)
stamp = st.one_of(near, near, hostile)
clock = st.one_of(st.floats(NOW - 1.0, NOW + 20.0), st.just(0.0), hostile)


@st.composite
def reads(draw) -> Read:
    index = draw(st.integers(0, PLAN.n_reads - 1))
    i, j = PLAN.read_order()[index]
    fields = dict(scan_id=draw(st.integers(0, 4)), index=index, count=PLAN.n_reads,
                  intensity_db=PLAN.intensities_db[i], angle=PLAN.angles[j],
                  ok=draw(st.booleans()) or draw(st.booleans()), found=draw(st.booleans()),
                  stamp=draw(stamp))
    if draw(st.integers(0, 4)) == 0:
        fields[draw(st.sampled_from(['index', 'count']))] = draw(st.integers(-3, 40))
    if draw(st.integers(0, 4)) == 0:
        fields[draw(st.sampled_from(['intensity_db', 'angle']))] = draw(hostile)
    return Read(**fields)


poses = st.builds(Pose2D, st.one_of(st.floats(-1.0, 1.0), hostile),
                  st.one_of(st.just(0.0), hostile), st.one_of(st.just(0.0), hostile))
events = st.one_of(
    st.tuples(st.just('read'), reads(), clock),
    st.tuples(st.just('odom'), st.tuples(stamp, poses), clock),
    # a robot standing still, before and after the scans near NOW
    st.tuples(st.just('odom'), st.tuples(st.sampled_from([NOW - 10.0, NOW + 10.0]),
                                         st.just(Pose2D(0.5, 0.0, 0.0))),
              st.floats(NOW + 5.0, NOW + 15.0)),
    st.tuples(st.just('tick'), st.none(), clock),
    # a whole scan at once, so that scans complete as often as not
    st.tuples(st.just('scan'), st.tuples(
        st.integers(0, 4), stamp,
        st.one_of(st.just([k < 3 for k in range(PLAN.n_reads)]),  # repeats happen
                  st.lists(st.booleans(), min_size=PLAN.n_reads, max_size=PLAN.n_reads))),
        clock),
)


def _finite_pose(p: Pose2D) -> bool:
    return all(math.isfinite(v) for v in (p.x, p.y, p.yaw))


@pytest.mark.parametrize('require_pose', [False, True])
def test_fuzz_events_in_any_order_release_only_consistent_scans(require_pose):
    released = []

    @FUZZ
    @given(st.lists(events, max_size=80), st.floats(0.0, 10.0), st.booleans())
    def run(evs, odom_wait, finish):
        sync = ScanSync(PLAN, SyncConfig(odom_wait=odom_wait, require_pose=require_pose))
        accepted: list[tuple[float, Pose2D]] = []
        last: tuple[Pose2D, np.ndarray] | None = None
        n_problems = 0
        outs = []
        for kind, value, now in evs:
            if kind == 'read':
                out = sync.add_read(value, now)
            elif kind == 'scan':
                scan_id, t, bits = value
                out = SyncOutput()
                for r in scan_reads(scan_id, t, lambda k, b=bits: b[k]):
                    step = sync.add_read(r, now)
                    out.scans += step.scans
                    out.problems += step.problems
            elif kind == 'odom':
                before = sum(sync.counters.values())
                out = sync.add_odom(value[0], value[1], now)
                if sum(sync.counters.values()) == before:
                    accepted.append(value)
            else:
                out = sync.tick(now)
            outs.append(out)
        if finish:
            outs.append(sync.finish())
            assert sync.waiting == 0
        for out in outs:
            n_problems += len(out.problems)
            assert all(p.counter and p.message for p in out.problems)
            released.extend(out.scans)
            for ready in out.scans:
                s = ready.scan
                assert s.code.shape == PLAN.shape and s.code.dtype == bool
                assert math.isfinite(s.start) and math.isfinite(s.end)
                assert 0.0 <= s.start <= s.end
                if require_pose:
                    assert ready.pose is not None
                if ready.pose is not None:
                    assert _finite_pose(ready.pose)
                    # the pose of the newest accepted odometry at or before the scan's end
                    assert any(p == ready.pose and t <= s.end for t, p in accepted)
                    if ready.repeated:
                        assert last is not None and not moved(last[0], ready.pose)
                        assert np.array_equal(last[1], s.code)
                    else:
                        last = (ready.pose, s.code)
                else:
                    assert not ready.repeated
        assert n_problems == sum(v for k, v in sync.counters.items() if k != 'repeated_scans')
        assert sync.waiting <= MAX_WAITING
    run()
    # the checks above ran on scans with a pose and (unless required) without one
    assert any(r.pose is not None for r in released)
    assert require_pose or any(r.pose is None for r in released)
