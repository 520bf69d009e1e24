"""The approach core and the motion executor's reports of its windows."""

from __future__ import annotations

import math

import pytest

from rfid_mpc_planner.approach import (
    ApproachCore,
    Command,
    Count,
    GateSettings,
    Log,
    PlannerEstimate,
    PlannerSettings,
    Problem,
    WINDOW_MEMORY,
    WindowOutcome,
    WindowReason,
    WindowReport,
    WindowStatus,
)

FAR = PlannerEstimate(True, 3.0, 0.2, 0.05, 0.05)
DONE, ABORTED, REFUSED = WindowStatus.DONE, WindowStatus.ABORTED, WindowStatus.REFUSED


def _core() -> ApproachCore:
    core = ApproachCore(PlannerSettings(), now=0.0)
    core.start(0.0)
    return core


def _window(core: ApproachCore, scan_id: int) -> float:
    """Command one window planned from scan ``scan_id``; the time it is over."""
    t = core.ready_at if math.isfinite(core.ready_at) else 0.0
    t += 0.1
    moves = [a for a in core.estimate(FAR, t, t, t, scan_id) if isinstance(a, Command)]
    assert len(moves) == 1 and moves[0].move
    return core.ready_at


def _report(status=DONE, reason=WindowReason.NONE, scan_id=7, turn=0.2, dist=0.5,
            elapsed=3.0) -> WindowReport:
    return WindowReport(status, reason, scan_id, turn, dist, elapsed)


def _of(actions, kind):
    return [a for a in actions if isinstance(a, kind)]


def test_a_done_window_is_counted_and_handed_back_without_a_warning():
    core = _core()
    _window(core, 7)
    out = core.motion_result(_report())
    assert _of(out, Count) == [Count('windows.done')]
    (outcome,) = _of(out, WindowOutcome)
    assert outcome.window == 1 and outcome.current and outcome.report.executed_distance == 0.5
    assert core.last_window == outcome
    assert not _of(out, Log) and not _of(out, Problem)


@pytest.mark.parametrize('status, reason, key', [
    (ABORTED, WindowReason.ODOM_STALE, 'windows.aborted.odom_stale'),
    (ABORTED, WindowReason.DURATION, 'windows.aborted.duration'),
    (ABORTED, WindowReason.STOP, 'windows.aborted.stop'),
    (REFUSED, WindowReason.INVALID, 'windows.refused'),
])
def test_a_window_not_done_is_counted_by_reason_and_warned_once(status, reason, key):
    core = _core()
    _window(core, 3)
    _window(core, 7)
    out = core.motion_result(_report(status, reason, turn=0.1, dist=0.05))
    assert _of(out, Count) == [Count(key)]
    (log,) = _of(out, Log)
    assert log.level == 'warn' and 'window 2' in log.text and str(reason) in log.text
    # The same window reported again: not counted, not warned again.
    again = core.motion_result(_report(status, reason))
    assert not _of(again, Count) and not _of(again, Log)
    assert [p.key for p in _of(again, Problem)] == ['unknown_window_results']


@pytest.mark.parametrize('report', [
    _report(None, WindowReason.NONE),
    _report(DONE, None),
    _report(DONE, WindowReason.ODOM_STALE),
    _report(ABORTED, WindowReason.NONE),
    _report(ABORTED, WindowReason.INVALID),
    _report(REFUSED, WindowReason.STOP),
    _report(dist=math.nan),
    _report(turn=math.inf),
    _report(elapsed=-1.0),
    _report(elapsed=math.nan),
], ids=['status', 'reason', 'done-why', 'aborted-none', 'aborted-invalid', 'refused-stop',
        'nan-distance', 'inf-turn', 'negative-elapsed', 'nan-elapsed'])
def test_a_malformed_report_is_a_problem_and_leaves_the_window_open(report):
    core = _core()
    _window(core, 7)
    out = core.motion_result(report)
    assert [type(a) for a in out] == [Problem] and out[0].key == 'bad_motion_results'
    assert core.last_window is None
    # The window's real report still counts.
    assert _of(core.motion_result(_report()), Count) == [Count('windows.done')]


@pytest.mark.parametrize('scan_id', [8, 0, -1, 2**40, '7', None])
def test_a_report_of_a_window_never_commanded_is_a_problem(scan_id):
    core = _core()
    _window(core, 7)
    out = core.motion_result(_report(scan_id=scan_id))
    assert [type(a) for a in out] == [Problem] and out[0].key == 'unknown_window_results'


def test_a_window_of_an_earlier_approach_is_counted_but_not_current_nor_warned():
    core = _core()
    _window(core, 7)
    core.start(core.ready_at)
    out = core.motion_result(_report(ABORTED, WindowReason.STOP))
    assert _of(out, Count) == [Count('windows.aborted.stop')]
    (outcome,) = _of(out, WindowOutcome)
    assert not outcome.current and core.last_window is None and not _of(out, Log)


def test_scan_ids_match_as_the_uint32_the_command_carries():
    core = _core()
    _window(core, 2**32 + 5)
    assert _of(core.motion_result(_report(scan_id=5)), Count) == [Count('windows.done')]


def test_only_the_latest_windows_are_remembered():
    core = _core()
    for k in range(WINDOW_MEMORY + 1):
        _window(core, 100 + k)
    assert _of(core.motion_result(_report(scan_id=100)), Problem)
    assert _of(core.motion_result(_report(scan_id=101)), Count) == [Count('windows.done')]


def test_a_report_of_a_turn_in_place_it_never_commanded_is_counted_not_a_problem():
    # The reader's base pointing turns the robot through the same executor: its reports
    # come on motion_result too, and are no fault.
    core = _core()
    _window(core, 7)
    turn = WindowReport(DONE, WindowReason.NONE, 9, 0.785, 0.0, 1.2, distance=0.0)
    assert core.motion_result(turn) == [Count('other_turn_results')]
    # A drive never commanded still is.
    drive = WindowReport(DONE, WindowReason.NONE, 9, 0.0, 0.5, 3.0, distance=0.5)
    assert [p.key for p in _of(core.motion_result(drive), Problem)] == ['unknown_window_results']


# --- a window ends when its motion ends (window_end) -----------------------------------------

def _plans(core: ApproachCore, scan_start: float, now: float, scan_id: int = 99) -> bool:
    """Whether a scan that started at ``scan_start`` is planned from (else it is counted as
    taken before the window's end)."""
    out = core.estimate(FAR, now, now, scan_start, scan_id)
    if any(isinstance(a, Command) for a in out):
        return True
    assert Count('scans_before_window_end') in out
    return False


def _timed(status=DONE, reason=WindowReason.NONE, scan_id=7, stamp=math.nan) -> WindowReport:
    return WindowReport(status, reason, scan_id, 0.2, 0.5, 3.0, stamp=stamp)


@pytest.mark.parametrize('status, reason', [(DONE, WindowReason.NONE),
                                            (ABORTED, WindowReason.NOT_FOLLOWING),
                                            (REFUSED, WindowReason.INVALID)])
def test_the_executors_report_ends_the_window_at_its_stamp(status, reason):
    core = _core()
    _window(core, 7)  # the MOVE goes out at 0.1; its 10 s window would end at 10.1
    core.motion_result(_timed(status, reason, stamp=3.0), now=3.05)
    assert core.ready_at == 3.0
    assert not _plans(core, 2.99, 4.0)  # started while the robot drove
    assert _plans(core, 3.0, 4.2)


def test_with_window_end_duration_a_window_lasts_its_full_duration():
    core = ApproachCore(PlannerSettings(gate=GateSettings(window_end='duration')), now=0.0)
    core.start(0.0)
    end = _window(core, 7)
    core.motion_result(_timed(stamp=3.0), now=3.05)
    assert core.ready_at == end == pytest.approx(10.1)
    assert not _plans(core, 3.0, 5.5)


def test_a_report_of_an_earlier_window_does_not_end_the_last_one():
    core = _core()
    _window(core, 7)
    core.motion_result(_timed(scan_id=7, stamp=3.0), now=3.0)
    end = _window(core, 8)  # the next MOVE, at 3.1
    core.motion_result(_timed(scan_id=7, stamp=4.0), now=4.0)  # 7 again: already reported
    core.motion_result(_timed(scan_id=9, stamp=4.0), now=4.0)  # no window of ours
    core.motion_result(WindowReport(DONE, WindowReason.NONE, 5, 0.3, 0.0, 1.0, stamp=4.0,
                                    distance=0.0), now=4.0)  # the reader's turn
    assert core.ready_at == end
    core.motion_result(_timed(scan_id=8, stamp=5.0), now=5.0)
    assert core.ready_at == 5.0


@pytest.mark.parametrize('stamp, now, end', [
    (math.nan, 3.5, 3.5),      # no stamp: when it came
    (0.0, 3.5, 3.5),           # unset (before the MOVE went out): when it came
    (7.0, 3.5, 3.5),           # stamped ahead of the planner's clock: when it came
    (2.0, 3.5, 2.0),
    (math.nan, None, 10.1),    # neither known: the window's duration
])
def test_a_reports_stamp_is_believed_between_the_move_and_its_arrival(stamp, now, end):
    core = _core()
    _window(core, 7)
    core.motion_result(_timed(stamp=stamp), now=now)
    assert core.ready_at == pytest.approx(end)


def test_a_malformed_report_ends_no_window():
    core = _core()
    end = _window(core, 7)
    core.motion_result(WindowReport(DONE, WindowReason.STOP, 7, 0.2, 0.5, 3.0, stamp=3.0),
                       now=3.0)
    core.motion_result(WindowReport(DONE, WindowReason.NONE, 7, math.nan, 0.5, 3.0,
                                    stamp=3.0), now=3.0)
    assert core.ready_at == end
