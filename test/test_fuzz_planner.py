"""The planner's approach core fed generated event sequences (see fuzzing.py), and the
node's parameters changed across their declared ranges at runtime.

The core is fuzzed directly: the estimates are generated messages (every field, stamps
anywhere in their range: negative, zero, far future, 2^31 - 1) converted as planner_node
converts them, between /diagnostics of any shape, ticks of any time (also an unset clock),
writer liveliness changes, goals, cancels and the motion executor's MotionResult reports
(converted as planner_node converts them; scan ids of commanded windows or any). For every
sequence: no exception, every command converts to a valid MotionCommand, a holding or
cancelling approach never moves the robot, an estimate from the future never moves it, a
STOP always says why (a typed outcome), a HOLD never ends the approach and every other STOP
outcome does; a report never commands anything, and is counted as a window's outcome only
if it is well formed and of a window commanded and not yet reported.
"""

from __future__ import annotations

import math

from fuzzing import build, check_command, estimates, FUZZ, labelled_motion_results, text, uint8
from hypothesis import given
from hypothesis import strategies as st
import pytest
from rclpy.parameter import Parameter

from rfid_mpc_planner.approach import (
    ApproachCore,
    Command,
    Count,
    GateSettings,
    Outcome,
    PlannerEstimate,
    PlannerSettings,
    Problem,
    Result,
    WindowOutcome,
)
from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.planner_node import (
    motion_command,
    PARAMS,
    PlannerNode,
    window_report,
)
from rfid_mpc_planner.watchdog import STALE, WRITER
from rfid_ros.convert import seconds

NOW = 1000.0
NAMES = ('rfid_localizer: localizer', 'rfid_reader: reader')

times = st.one_of(st.none(), st.floats(NOW - 100.0, NOW + 100.0),
                  st.sampled_from([0.0, -1e9, 2.0**31 - 1]))
statuses = st.lists(st.tuples(st.one_of(st.sampled_from(NAMES), text),
                              st.one_of(st.sampled_from([0, 1, 2, 3]), uint8, st.just(-1)),
                              text), max_size=4)


@st.composite
def timed_estimates(draw):
    """An estimate and the planner's time at its arrival: any, or just after its stamp."""
    msg = draw(estimates(NOW))
    if draw(st.booleans()):
        return 'estimate', msg, draw(times)
    return 'estimate', msg, seconds(msg.header.stamp) + draw(st.floats(0.0, 2.0))


events = st.one_of(
    timed_estimates(),
    st.tuples(st.just('status'), statuses, times),
    st.tuples(st.just('tick'), times),
    st.tuples(st.just('writer'), st.booleans(), times),
    st.tuples(st.just('goal'), st.one_of(st.floats(allow_nan=True), st.just(0.0)), times),
    st.tuples(st.just('cancel'), times),
    st.tuples(st.just('complete_cancel'), times),
    # A report (and whether it is well formed) of any scan, or (True) of the latest window
    # commanded.
    st.tuples(st.just('result'), labelled_motion_results(NOW), st.booleans()),
)


def _step(core: ApproachCore, event) -> tuple[list, bool]:
    """Apply one event; returns the actions and whether a MOVE is forbidden for it."""
    kind = event[0]
    if kind == 'estimate':
        msg, now = event[1], event[2]
        stamp, start = seconds(msg.header.stamp), seconds(msg.scan_start)
        future = now is not None and max(stamp, start) - now > 1.0
        # A usable estimate is itself the news that the localizer is alive and current: it
        # ends a hold on a lost or stale estimate publisher (the watchdog's rule), not one on
        # a watched node at ERROR.
        others = set(core.watchdog.faults) - {WRITER, STALE}
        held = core.cancelling or (core.watchdog.active and bool(others))
        return core.estimate(PlannerEstimate.of(msg), now, stamp, start, msg.scan_id,
                             msg), held or future
    if kind == 'status':
        return core.statuses(event[1], event[2]), True
    if kind == 'tick':
        return core.tick(event[1]), True
    if kind == 'writer':
        return core.writer(event[1], event[2]), True
    if kind == 'goal':
        if core.accept_goal(event[1]) is None:
            return core.start(event[2], event[1]), True
        return [], True
    if kind == 'cancel':
        return core.cancel(event[1]), True
    if kind == 'result':
        return core.motion_result(window_report(event[1][0])), True
    return core.complete_cancel(event[1]), True


# The paper's planner and the default (active) one in every run; the other modes share their
# event handling and run in the full set.
@pytest.mark.parametrize('mode', ['paper', pytest.param('free', marks=pytest.mark.full),
                                  pytest.param('robust', marks=pytest.mark.full), 'active'])
def test_the_approach_core_under_any_events(mode):
    counts = {'move': 0, 'hold': 0, 'refused': 0, 'reported': 0, 'bad_report': 0}

    @FUZZ
    @given(st.lists(events, min_size=1, max_size=12), st.booleans())
    def run(sequence, empty_watch):
        gate = GateSettings(fault_statuses=() if empty_watch else NAMES)
        core = ApproachCore(PlannerSettings(mpc=MpcConfig(mode=mode), gate=gate), now=None)
        core.start(None)
        open_windows: set[int] = set()  # scan ids of MOVEs not yet reported
        latest: list[int] = []
        for event in sequence:
            active = core.active
            if event[0] == 'result' and event[2] and latest:
                event[1][0].scan_id = latest[-1]
            actions, no_move = _step(core, event)
            if event[0] == 'result':
                msg, well_formed = event[1]
                counted = [a for a in actions if isinstance(a, Count)]
                valid = well_formed and msg.scan_id in open_windows
                # A turn in place of no window of ours: another commander's (the reader's).
                other_turn = well_formed and not valid and msg.distance == 0.0
                assert bool(counted) == (valid or other_turn), (msg, actions)
                assert len([a for a in actions if isinstance(a, WindowOutcome)]) == valid
                if valid:
                    open_windows.discard(msg.scan_id)
                    counts['reported'] += 1
                    assert counted[0].key.startswith('windows.')
                elif other_turn:
                    assert [a.key for a in actions] == ['other_turn_results']
                else:
                    counts['bad_report'] += 1
                    assert [type(a) for a in actions] == [Problem]
            for a in actions:
                if isinstance(a, Command):
                    check_command(motion_command(a, NOW, 'base_link'))
                    if a.move:
                        open_windows.add(a.scan_id & 0xFFFFFFFF)
                        latest.append(a.scan_id & 0xFFFFFFFF)
                        counts['move'] += 1
                        assert not no_move, (event, a)
                        assert a.duration == core.settings.mpc.window
                        assert a.outcome is Outcome.NONE
                    else:
                        assert a.outcome is not Outcome.NONE and a.reason
                        counts['hold'] += a.outcome is Outcome.HOLD
                if isinstance(a, Result):
                    assert a.outcome not in (Outcome.NONE, Outcome.HOLD)
                    assert active and not core.active
                if isinstance(a, Problem):
                    counts['refused'] += a.key in ('bad_estimates', 'future_estimates')
                    assert a.text
            if empty_watch and event[0] == 'status':
                assert not [a for a in actions if isinstance(a, Command)]
    run()
    # The generator reaches every kind of behaviour.
    assert counts['move'] and counts['hold'] and counts['refused']
    assert counts['bad_report']


def test_window_reports_of_commanded_windows_under_any_reports():
    """Windows commanded one after another, reports of any shape between them (of any scan,
    or of a window commanded, reported or not): each window is counted at most once, only
    by a well-formed report, its number is the window's, and a report never commands."""
    counts = {'reported': 0, 'ignored': 0}
    far = PlannerEstimate(True, 3.0, 0.2, 0.05, 0.05)

    @FUZZ
    @given(st.lists(st.one_of(
        st.tuples(st.just('window'), st.integers(0, 2**32 - 1)),
        st.tuples(st.just('result'), labelled_motion_results(NOW), st.integers(-1, 8))),
        min_size=1, max_size=16))
    def run(sequence):
        core = ApproachCore(now=0.0)
        core.start(0.0)
        windows: list[int] = []  # scan id of each window commanded, in order
        reported: set[int] = set()
        t = 0.0
        for event in sequence:
            if event[0] == 'window':
                t = core.ready_at + 0.1
                moves = [a for a in core.estimate(far, t, t, t, event[1])
                         if isinstance(a, Command)]
                assert len(moves) == 1 and moves[0].move
                windows.append(event[1])
                continue
            (msg, well_formed), pick = event[1], event[2]
            if 0 <= pick < len(windows):
                msg.scan_id = windows[pick]
            actions = core.motion_result(window_report(msg))
            assert not [a for a in actions if isinstance(a, Command)]
            # The window it may be of: the latest commanded from that scan.
            numbers = [k + 1 for k, s in enumerate(windows) if s == msg.scan_id]
            open_ = bool(numbers) and numbers[-1] not in reported
            outcomes = [a for a in actions if isinstance(a, WindowOutcome)]
            if well_formed and open_:
                assert len(outcomes) == 1 and outcomes[0].window == numbers[-1]
                assert outcomes[0].current and core.last_window == outcomes[0]
                reported.add(numbers[-1])
                counts['reported'] += 1
            elif well_formed and msg.distance == 0.0:
                # a turn in place of no open window: another commander's, counted apart
                assert [a.key for a in actions] == ['other_turn_results']
            else:
                assert not outcomes and [type(a) for a in actions] == [Problem]
                counts['ignored'] += 1
    run()
    assert counts['reported'] and counts['ignored']


def _in_range(p) -> st.SearchStrategy:
    if isinstance(p.default, bool):
        return st.booleans()
    if p.choices:
        return st.sampled_from(p.choices)
    if isinstance(p.default, str):
        return text
    if isinstance(p.default, int):
        return st.integers(int(p.min), int(p.max))
    if isinstance(p.default, float):
        return st.floats(p.min, p.max)
    if p.default and isinstance(p.default[0], str):
        return st.lists(text, max_size=3)
    lo, hi = p.min if p.min is not None else -1e6, p.max if p.max is not None else 1e6
    return st.lists(st.floats(lo, hi), min_size=1, max_size=5)


def test_runtime_parameter_changes_across_the_declared_ranges(context):
    """A change within a parameter's declared range is accepted and applied, or refused with
    a reason; it never breaks the node (its settings always make a valid core)."""
    node = build(PlannerNode, 'plan_params', context)
    specs = [p for p in PARAMS if not p.read_only]
    outcomes = {'accepted': 0, 'refused': 0}

    @FUZZ
    @given(st.lists(st.sampled_from(specs).flatmap(
        lambda p: st.tuples(st.just(p.name), _in_range(p))), min_size=1, max_size=3))
    def run(changes):
        results = node.set_parameters([Parameter(n, value=v) for n, v in changes])
        for r in results:
            if r.successful:
                outcomes['accepted'] += 1
            else:
                outcomes['refused'] += 1
                assert r.reason
        # Whatever was accepted is what the core now runs with.
        mpc = node.core.settings.mpc
        assert mpc.mode == node.params['mode'] and mpc.window == node.params['window']
        assert node.core.settings.gate.fault_statuses == tuple(node.params['fault_statuses'])
    try:
        run()
        assert outcomes['accepted'] and outcomes['refused']
    finally:
        node.destroy_node()


def test_no_estimate_is_planned_from_twice_across_any_gate():
    """Scans stamped in any order: the core plans at most once per window."""
    @FUZZ
    @given(st.lists(st.floats(0.0, 100.0), min_size=1, max_size=20))
    def run(starts):
        core = ApproachCore(now=0.0)
        core.start(0.0)
        now = 0.0
        ends: list[float] = []
        for start in starts:
            now = max(now, start) + 0.01
            for a in core.estimate(PlannerEstimate(True, 5.0, 0.1, 0.5, 0.1), now, start,
                                   start):
                if isinstance(a, Command) and a.move:
                    assert all(start >= e - 1e-6 for e in ends)
                    ends.append(now + a.duration)
        assert math.isfinite(now)
    run()
