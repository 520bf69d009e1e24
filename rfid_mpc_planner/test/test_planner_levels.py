"""Levels in the planner: probe edges from the sensor model, arrival on the scan's evidence."""

from __future__ import annotations

from dataclasses import replace
import math
from types import SimpleNamespace

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from rfid_core.sensor_model import LinkBudgetModel, range_table_for_levels, RangeTableModel
from rfid_mpc_planner.approach import (
    Approach,
    ApproachSettings,
    confirmed,
    level_ahead,
    Outcome,
    PlannerEstimate,
)
from rfid_mpc_planner.config import MpcConfig, read_range_edges, with_model_edges
from rfid_mpc_planner.mpc import probe_distance

SIX = range_table_for_levels(6)
ACTIVE4 = MpcConfig(mode='active')
ACTIVE6 = with_model_edges(ACTIVE4, SIX)
SETTINGS = ApproachSettings()


def _code(model, x, y):
    """The flat code the model expects for a tag at x, y (base frame)."""
    return tuple(bool(b) for b in model.expected_code(np.array(x), np.array(y)).reshape(-1))


def _estimate(r, b=0.0, sr=0.02, code=()):
    return PlannerEstimate(True, r, b, sr, 0.0, code=code)


def test_probe_edges_are_the_models_read_ranges_straight_ahead():
    assert read_range_edges(RangeTableModel()) == (1.0, 2.0, 3.0, 4.0)
    assert ACTIVE6.probe_edges == SIX.ranges and ACTIVE6.scan_angles == SIX.plan.angles
    link = LinkBudgetModel()
    assert read_range_edges(link) == pytest.approx([link.read_range(i) for i in
                                                    link.plan.intensities_db])
    with pytest.raises(ValueError, match='grow'):
        read_range_edges(RangeTableModel(ranges=(1.0, 1.0, 3.0, 4.0)))


def test_the_short_levels_are_probe_edges_too():
    # 0.8 m away, vague: the 4-level plan has no edge in reach short of the stand-off beyond
    # 1 m, the 6-level plan puts its 0.5 m read range on the tag.
    assert probe_distance(0.8, 0.2, ACTIVE4) is None
    assert probe_distance(0.8, 0.2, ACTIVE6) == pytest.approx(0.8 - SIX.ranges[1])


def test_the_level_ahead_of_a_code():
    assert level_ahead(_estimate(0.2, code=_code(SIX, 0.2, 0.0)), ACTIVE6) == 0
    assert level_ahead(_estimate(0.4, code=_code(SIX, 0.4, 0.0)), ACTIVE6) == 1
    assert level_ahead(_estimate(0.2, code=_code(SIX, -0.2, 0.0)), ACTIVE6) == -1  # behind
    assert level_ahead(_estimate(0.2), ACTIVE6) is None                   # no code
    assert level_ahead(_estimate(0.2, code=(True,) * 12), ACTIVE6) is None  # another plan


def test_only_a_level_inside_eps_confirms():
    near = _estimate(0.2, code=_code(SIX, 0.2, 0.0))
    assert confirmed(near, ACTIVE6) is True
    assert confirmed(_estimate(0.2, code=_code(SIX, 0.4, 0.0)), ACTIVE6) is False
    # the paper's levels have no read range inside eps: the scan cannot tell
    assert confirmed(_estimate(0.2, code=_code(RangeTableModel(), 0.2, 0.0)), ACTIVE4) is None


def test_a_belief_inside_eps_without_evidence_looks_again():
    # The belief says 0.2 +- 0.02 m, but the scan did not read the tag at 0.25 m straight
    # ahead: not arrived; a step toward the estimate (at least confirm_step, clamped).
    est = _estimate(0.2, code=_code(SIX, 0.4, 0.0))
    approach = Approach()
    d = approach.decide(est, ACTIVE6, SETTINGS)
    assert not d.stop
    assert d.plan.headings[0] == pytest.approx(0.0)
    safe = 0.2 - SETTINGS.safety_sigma * 0.02 - ACTIVE6.min_distance
    assert d.plan.distances[0] == pytest.approx(min(safe, max(0.05, 0.2 - ACTIVE6.standoff)))
    assert approach.unconfirmed == 1
    # The same belief with the evidence arrives.
    d = Approach().decide(_estimate(0.2, code=_code(SIX, 0.2, 0.0)), ACTIVE6, SETTINGS)
    assert d.stop and d.outcome is Outcome.ARRIVED


def test_evidence_arrives_even_when_the_belief_is_vague():
    # Read at 0.25 m straight ahead with the estimate inside eps: arrived on the evidence
    # though range + stddev is not inside eps.
    d = Approach().decide(_estimate(0.25, sr=0.12, code=_code(SIX, 0.2, 0.0)), ACTIVE6,
                          SETTINGS)
    assert d.outcome is Outcome.ARRIVED
    assert not Approach().decide(_estimate(0.25, sr=0.12), ACTIVE6, replace(
        SETTINGS, confirm_arrival=False)).stop


def test_evidence_against_the_belief_outside_eps_does_not_arrive():
    # Read at the lowest level while the belief is 1 m away: no arrival on one look; the
    # guard (test_guard.py) allows no step toward a tag the lowest level hears, so it looks
    # again. Without the guard it plans on.
    d = Approach().decide(_estimate(1.0, code=_code(SIX, 0.2, 0.0)), ACTIVE6, SETTINGS)
    assert not d.stop and d.plan.distances[0] == 0.0
    d = Approach().decide(_estimate(1.0, code=_code(SIX, 0.2, 0.0)), ACTIVE6,
                          replace(SETTINGS, guard_factor=0.0))
    assert not d.stop and d.plan.distances[0] > 0.1


def test_after_the_tries_the_belief_alone_decides_without_the_guard():
    est = _estimate(0.2, code=_code(SIX, 0.4, 0.0))
    approach = Approach()
    settings = replace(SETTINGS, confirm_tries=2, guard_factor=0.0)
    assert not approach.decide(est, ACTIVE6, settings).stop
    assert not approach.decide(est, ACTIVE6, settings).stop
    assert approach.decide(est, ACTIVE6, settings).outcome is Outcome.ARRIVED
    approach.reset()
    assert approach.unconfirmed == 0
    # With the guard the belief alone never arrives: the lowest level has not heard the tag
    # (test_guard.py).
    approach = Approach()
    settings = replace(settings, guard_factor=SETTINGS.guard_factor)
    assert not any(approach.decide(est, ACTIVE6, settings).stop for _ in range(5))


def test_without_a_level_inside_eps_or_without_a_code_the_rule_is_the_old_one():
    est4 = _estimate(0.2, code=_code(RangeTableModel(), 0.2, 0.0))
    assert Approach().decide(est4, ACTIVE4, SETTINGS).outcome is Outcome.ARRIVED
    assert Approach().decide(_estimate(0.2), ACTIVE6, SETTINGS).outcome is Outcome.ARRIVED
    # (without the guard, which never lets the belief alone arrive: test_guard.py)
    off = replace(SETTINGS, confirm_arrival=False, guard_factor=0.0)
    est6 = _estimate(0.2, code=_code(SIX, 0.4, 0.0))
    assert Approach().decide(est6, ACTIVE6, off).outcome is Outcome.ARRIVED


def test_the_other_modes_ignore_the_evidence():
    est = _estimate(0.2, code=_code(SIX, 0.4, 0.0))
    paper = replace(ACTIVE6, mode='paper')
    assert Approach().decide(est, paper, SETTINGS).outcome is Outcome.ARRIVED


def test_an_estimate_carries_a_code_of_bools_or_none():
    source = SimpleNamespace(found=True, range=1.0, bearing=0.0, range_stddev=0.1,
                             bearing_stddev=0.1, range_lower=0.5, code=[True, False, 1, 0])
    assert PlannerEstimate.of(source).code == (True, False, True, False)
    for garbage in (['x'], [2], [0.5], 7, None, [math.nan]):
        assert PlannerEstimate.of(replace_code(source, garbage)).code == ()


def replace_code(source, code):
    return SimpleNamespace(**{**vars(source), 'code': code})


def test_settings_are_validated():
    for bad in ({'confirm_step': -0.1}, {'confirm_tries': 0}, {'confirm_step': math.nan}):
        with pytest.raises(ValueError):
            ApproachSettings(**bad)
    with pytest.raises(ValueError, match='scan_angles'):
        MpcConfig(scan_angles=(0.5, 0.0))


@settings(max_examples=300, deadline=None)
@given(r=st.floats(0.0, 5.0), b=st.floats(-math.pi, math.pi), sr=st.floats(0.0, 2.0),
       code=st.lists(st.booleans(), max_size=24), tries=st.integers(0, 6))
def test_any_code_gives_a_safe_command_that_never_drives_through_the_near_edge(r, b, sr, code,
                                                                               tries):
    approach = Approach()
    approach.unconfirmed = tries
    d = approach.decide(_estimate(r, b, sr, tuple(code)), ACTIVE6, SETTINGS)
    if d.stop:
        assert d.outcome is Outcome.ARRIVED
        return
    distance = d.plan.distances[0]
    assert math.isfinite(distance) and distance >= 0.0
    assert distance <= max(0.0, r - SETTINGS.safety_sigma * sr - ACTIVE6.min_distance) + 1e-9


def test_inside_eps_without_an_arrival_the_steps_are_short():
    # 0.25 +- 0.1 m, the paper's levels (no scan can confirm), no stddev margin: not sure
    # enough to arrive; the step toward the stand-off (0.10 m) is cut to confirm_max_step.
    est = _estimate(0.25, sr=0.1)
    loose = replace(SETTINGS, safety_sigma=0.0)
    d = Approach().decide(est, ACTIVE4, loose)
    assert not d.stop and d.plan.distances[0] == pytest.approx(loose.confirm_max_step)
    d = Approach().decide(est, ACTIVE4, replace(loose, confirm_max_step=0.0))
    assert d.plan.distances[0] == pytest.approx(0.25 - ACTIVE4.standoff)


def test_a_step_the_clamp_cut_short_is_no_arrival():
    # A near-uniform belief whose mean falls inside eps: the clamp leaves no step, which in
    # active mode is a turn and another look, not an arrival; at the stand-off it arrives.
    vague = _estimate(0.17, sr=3.2)
    d = Approach().decide(vague, ACTIVE4, SETTINGS)
    assert not d.stop and d.plan.distances[0] == 0.0
    at_standoff = _estimate(ACTIVE4.standoff + 0.005, sr=3.2)
    assert Approach().decide(at_standoff, ACTIVE4, SETTINGS).outcome is Outcome.ARRIVED
    # the paper's mode keeps its rule
    paper = replace(ACTIVE4, mode='paper')
    assert Approach().decide(vague, paper, SETTINGS).outcome is Outcome.ARRIVED
