"""RunMonitor: an approach's record from its samples in the order the topics deliver them."""

from __future__ import annotations

import math

import pytest

from rfid_core.names import READER_TURN_REASON
from rfid_core.run_data import (
    CommandSample,
    EstimateSample,
    MOVE,
    OUTCOME_ARRIVED,
    OUTCOME_HOLD,
    PoseSample,
    STOP,
)
from rfid_core.run_monitor import ResultSample, RunMonitor, stamp_ns

TAG = (2.0, 0.0)


def _move(t: float, scan_id: int, reason: str = 'plan') -> CommandSample:
    return CommandSample(t, MOVE, 0, 0.1, 0.5, 10.0, 0.0, 0.4, scan_id, reason)


def _stop(t: float, outcome: int = OUTCOME_ARRIVED) -> CommandSample:
    return CommandSample(t, STOP, outcome, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 'arrived')


def _estimate(scan_id: int, found: bool = True, scan_start: float = 0.5) -> EstimateSample:
    return EstimateSample(1.0, scan_id, found, 1.9, 0.05, 0.2, 0.1, 'adaptive', scan_start)


def _result(scan_id: int, t: float) -> ResultSample:
    return ResultSample(scan_id, stamp_ns(t), 'done', 'none', 0.1, 0.5)


def test_a_window_is_complete_once_its_command_and_its_estimate_are_in():
    m = RunMonitor(TAG, 0.3)
    assert m.command(_move(1.0, 7)) == []  # no true pose yet: nothing to record it with
    m.pose(PoseSample(0.9, 0.0, 0.0, 0.0))
    assert m.command(_move(1.0, 7)) == []  # its estimate is still on the wire
    (w,) = m.estimate(_estimate(7))
    assert (w.window, w.scan_id, w.est_range, w.true_range) == (1, 7, 1.9, 2.0)
    assert m.record.first_scan_start == 0.5 and m.record.start_time == 1.0
    # a scan that did not find the tag leaves the window's estimate unknown
    m.pose(PoseSample(2.0, 0.5, 0.0, 0.0))
    m.estimate(_estimate(8, found=False))
    (w2,) = m.command(_move(3.0, 8))
    assert math.isnan(w2.est_range) and w2.time == 2.0 and w2.true_range == 1.5


def test_reports_before_their_command_count_and_the_readers_turns_do_not():
    m = RunMonitor(TAG, 0.3)
    m.pose(PoseSample(0.0, 0.0, 0.0, 0.0))
    m.result(_result(3, 1.0))  # the planner's window, reported before its command arrives
    m.result(_result(4, 2.0))  # the reader's turn, reported before its command arrives
    m.command(_move(2.0, 4, reason=f'{READER_TURN_REASON} ab12-1'))
    m.command(_move(1.0, 3))
    m.command(_move(3.0, 4))
    m.result(_result(4, 2.0))  # again the turn's: not the window of scan 4
    assert [w.scan_id for w in m.record.windows] == [3, 4]
    assert [w.motion_status for w in m.record.windows] == ['done', '']
    assert m.reader_turns == 1


def test_the_stop_that_ends_the_approach_ends_its_path():
    m = RunMonitor(TAG, 0.3)
    m.pose(PoseSample(0.0, 0.0, 0.0, 0.0))
    m.command(_move(1.0, 1))
    for k, x in enumerate((0.5, 1.0, 1.6, 1.75)):
        m.pose(PoseSample(2.0 + k, x, 0.0, 0.0))
    m.command(_stop(4.0, OUTCOME_HOLD))  # a hold: the approach goes on
    assert not m.done
    m.pose(PoseSample(6.0, 1.9, 0.0, 0.0))  # stamped after the STOP, delivered before it
    m.command(_stop(5.5))
    assert m.done and m.record.outcome == 'arrived' and m.record.reason == ''
    assert m.record.elapsed == pytest.approx(4.5)
    assert m.record.final_true_range == pytest.approx(0.25)
    assert m.record.closest_approach == pytest.approx(0.25)
    m.pose(PoseSample(7.0, 2.0, 0.0, 0.0))
    m.command(_move(8.0, 2))
    assert len(m.record.windows) == 1 and m.record.closest_approach == pytest.approx(0.25)


def test_finishing_reports_the_windows_whose_estimate_never_came():
    m = RunMonitor(TAG, 0.3)
    m.pose(PoseSample(0.0, 0.0, 0.0, 0.0))
    m.command(_move(1.0, 1))
    (w,) = m.finish('timeout', 'not over after 600 s')
    assert w.scan_id == 1 and math.isnan(w.est_range)
    assert (m.record.outcome, m.record.reason) == ('timeout', 'not over after 600 s')
