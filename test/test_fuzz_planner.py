"""The planner's approach core fed generated event sequences (see fuzzing.py), and the
node's parameters changed across their declared ranges at runtime.

The core is fuzzed directly: the estimates are generated messages (every field, stamps
anywhere in their range: negative, zero, far future, 2^31 - 1) converted as planner_node
converts them, between /diagnostics of any shape, ticks of any time (also an unset clock),
writer liveliness changes, goals and cancels. For every sequence: no exception, every command
converts to a valid MotionCommand, a holding or cancelling approach never moves the robot,
an estimate from the future never moves it, a STOP always says why (a typed outcome), a
HOLD never ends the approach and every other STOP outcome does.
"""

from __future__ import annotations

import math

from fuzzing import build, check_command, estimates, FUZZ, text, uint8
from hypothesis import given
from hypothesis import strategies as st
import pytest
from rclpy.parameter import Parameter

from rfid_mpc_planner.approach import (
    ApproachCore,
    Command,
    GateSettings,
    Outcome,
    PlannerEstimate,
    PlannerSettings,
    Problem,
    Result,
)
from rfid_mpc_planner.config import MpcConfig
from rfid_mpc_planner.planner_node import motion_command, PARAMS, PlannerNode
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
)


def _step(core: ApproachCore, event) -> tuple[list, bool]:
    """Apply one event; returns the actions and whether a MOVE is forbidden for it."""
    kind = event[0]
    holding = core.holding or core.cancelling
    if kind == 'estimate':
        msg, now = event[1], event[2]
        stamp, start = seconds(msg.header.stamp), seconds(msg.scan_start)
        future = now is not None and max(stamp, start) - now > 1.0
        return core.estimate(PlannerEstimate.of(msg), now, stamp, start, msg.scan_id,
                             msg), holding or future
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
    return core.complete_cancel(event[1]), True


@pytest.mark.parametrize('mode', ['paper', 'free', 'robust', 'active'])
def test_the_approach_core_under_any_events(mode):
    counts = {'move': 0, 'hold': 0, 'refused': 0}

    @FUZZ
    @given(st.lists(events, min_size=1, max_size=12), st.booleans())
    def run(sequence, empty_watch):
        gate = GateSettings(fault_statuses=() if empty_watch else NAMES)
        core = ApproachCore(PlannerSettings(mpc=MpcConfig(mode=mode), gate=gate), now=None)
        core.start(None)
        for event in sequence:
            active = core.active
            actions, no_move = _step(core, event)
            for a in actions:
                if isinstance(a, Command):
                    check_command(motion_command(a, NOW, 'base_link'))
                    if a.move:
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
