"""The approach core and the motion executor's reports of its windows."""

from __future__ import annotations

import math

import pytest

from rfid_mpc_planner.approach import (
    ApproachCore,
    Command,
    Count,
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
