"""The approach's guard: no window drives into where the reads allow the tag to be."""

from __future__ import annotations

from dataclasses import replace
import math
from types import SimpleNamespace

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from rfid_core.sensor_model import DEFAULT_LEVELS, range_table_for_levels
from rfid_mpc_planner.approach import (
    Approach,
    ApproachSettings,
    clearance,
    guard_edges,
    lowest_heard,
    Outcome,
    PlannerEstimate,
    reads_lower,
)
from rfid_mpc_planner.config import MpcConfig, with_model_edges

MODEL = range_table_for_levels(DEFAULT_LEVELS)
ACTIVE = with_model_edges(MpcConfig(mode='active'), MODEL)
N_ANGLES = len(ACTIVE.scan_angles)
N_LEVELS = len(ACTIVE.probe_edges)
AHEAD = min(range(N_ANGLES), key=lambda j: abs(ACTIVE.scan_angles[j]))
SETTINGS = ApproachSettings()
UNGUARDED = replace(SETTINGS, guard_factor=0.0)


def _code(lowest: int, angles: tuple[int, ...] = (AHEAD,)) -> tuple[bool, ...]:
    """A scan that heard the tag at ``lowest`` and every level above, at ``angles``."""
    return tuple(i >= lowest and j in angles for i in range(N_LEVELS) for j in range(N_ANGLES))


def _wrong(r: float, code: tuple[bool, ...], sr: float = 0.02, b: float = 0.0,
           **kw) -> PlannerEstimate:
    """A confident belief at ``r``: range_lower just short of it."""
    return PlannerEstimate(True, r, b, sr, 0.02, range_lower=max(0.0, r - 2.0 * sr), code=code,
                           **kw)


def _step(d) -> float:
    assert not d.stop
    return d.plan.distances[0]


def test_the_guard_edges_grow_at_most_as_the_lowest_levels_do():
    # 0.25 .. 1 m follow 20 dB per decade, 3 dB apart; the table's 2, 3, 4 m do not.
    assert ACTIVE.probe_edges == pytest.approx((0.25, 0.354, 0.5, 0.707, 1.0, 2.0, 3.0, 4.0),
                                               abs=1e-3)
    assert guard_edges(ACTIVE) == pytest.approx(
        (0.25, 0.354, 0.5, 0.707, 1.0, 1.414, 2.0, 2.828), abs=3e-3)
    # The paper's four levels grow slower than 1 -> 2: unchanged.
    paper = MpcConfig(mode='active')
    assert guard_edges(paper) == paper.probe_edges


def test_the_issues_case_a_belief_overstating_the_range_is_not_driven():
    # The tag at 0.34 m: heard straight ahead at 0.35 m and up, not at 0.25 m. The belief says
    # 0.64 +- 0.07 m. Without the guard the robot drives to its near edge, into the tag.
    est = _wrong(0.64, _code(1), sr=0.07)
    assert _step(Approach().decide(est, ACTIVE, UNGUARDED)) > 0.34 - 0.05
    step = _step(Approach().decide(est, ACTIVE, SETTINGS))
    assert step <= SETTINGS.guard_factor * 0.25 - SETTINGS.guard_clearance + 1e-9
    assert 0.34 - step >= 0.05


@settings(max_examples=200, deadline=None)
@given(lowest=st.integers(-1, N_LEVELS - 1), r=st.floats(0.05, 5.0),
       sr=st.floats(0.0, 0.3), bearing=st.floats(-math.pi, math.pi),
       angle=st.integers(0, N_ANGLES - 1))
def test_no_belief_makes_a_window_longer_than_the_reads_allow(lowest, r, sr, bearing, angle):
    # Whatever the belief (range, stddev, bearing, its lower bound), a tag at least as far as
    # the reads say (reads_lower) is never brought within the clearance.
    code = _code(lowest, (angle,)) if lowest >= 0 else (False,) * (N_LEVELS * N_ANGLES)
    est = _wrong(r, code, sr=sr, b=bearing)
    d = Approach().decide(est, ACTIVE, SETTINGS)
    bound = reads_lower(lowest_heard(est, ACTIVE), bearing, ACTIVE, SETTINGS)
    assert math.isfinite(bound)
    if not d.stop:
        assert d.plan.distances[0] <= max(0.0, bound - SETTINGS.guard_clearance) + 1e-9


def test_the_bound_follows_the_lowest_level_heard():
    assert reads_lower(0, 0.0, ACTIVE, SETTINGS) == 0.0
    for level in range(1, N_LEVELS):
        assert reads_lower(level, 0.0, ACTIVE, SETTINGS) == pytest.approx(
            SETTINGS.guard_factor * guard_edges(ACTIVE)[level - 1])
    # heard nowhere: beyond the top level where the scan looked
    assert reads_lower(-1, 0.0, ACTIVE, SETTINGS) == pytest.approx(
        SETTINGS.guard_factor * guard_edges(ACTIVE)[-1])
    # toward a bearing the scan did not look at, nothing is known: turn, then look
    assert reads_lower(5, 1.2, ACTIVE, SETTINGS) == 0.0
    # no code, or no guard: no bound
    assert reads_lower(None, 0.0, ACTIVE, SETTINGS) == math.inf
    assert reads_lower(3, 0.0, ACTIVE, UNGUARDED) == math.inf


def test_a_lone_read_is_a_reflection_not_the_lowest_level():
    code = list(_code(4))
    code[0 * N_ANGLES + 0] = True  # level 0 at the first angle, nothing above it there
    assert lowest_heard(_wrong(0.9, tuple(code)), ACTIVE) == 4
    assert lowest_heard(_wrong(0.9, _code(2, (0,))), ACTIVE) == 2
    assert lowest_heard(_wrong(0.9, ()), ACTIVE) is None


def test_toward_a_bearing_the_scan_did_not_look_at_the_robot_only_turns():
    est = _wrong(0.8, _code(3, (N_ANGLES - 1,)), b=1.3)
    d = Approach().decide(est, ACTIVE, SETTINGS)
    assert _step(d) == 0.0 and d.plan.headings[0] == pytest.approx(1.3)


def test_heard_by_the_lowest_level_the_robot_stops_and_arrives_on_the_readers_word():
    # The belief says 0.6 m; the scan heard the tag straight ahead at 0.25 m. No step is safe:
    # the robot looks again, and after guard_confirmations such looks it has arrived.
    a = Approach()
    est = _wrong(0.6, _code(0))
    assert _step(a.decide(est, ACTIVE, SETTINGS)) == 0.0
    d = a.decide(est, ACTIVE, SETTINGS)
    assert d.stop and d.outcome is Outcome.ARRIVED
    # a look that did not confirm starts the count again
    a = Approach()
    a.decide(est, ACTIVE, SETTINGS)
    assert _step(a.decide(_wrong(0.6, _code(0, (0,))), ACTIVE, SETTINGS)) == 0.0
    assert not a.decide(est, ACTIVE, SETTINGS).stop


def test_without_a_code_the_belief_decides_as_before():
    est = _wrong(0.64, (), sr=0.07)
    assert _step(Approach().decide(est, ACTIVE, SETTINGS)) == pytest.approx(
        _step(Approach().decide(est, ACTIVE, UNGUARDED)))


def test_other_modes_are_not_guarded():
    paper = replace(ACTIVE, mode='paper')
    est = _wrong(0.64, _code(1), sr=0.07)
    assert _step(Approach().decide(est, paper, SETTINGS)) == pytest.approx(
        _step(Approach().decide(est, paper, UNGUARDED)))


def test_the_clearance_is_measured_from_the_footprint():
    assert clearance(ACTIVE, SETTINGS) == SETTINGS.guard_clearance
    assert clearance(SimpleNamespace(footprint_radius=0.2), SETTINGS) == pytest.approx(
        SETTINGS.guard_clearance + 0.2)
