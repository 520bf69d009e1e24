"""Tests of the per-estimate decision: arrival, final step, safety clamp, search, checks."""

from __future__ import annotations

from dataclasses import replace
import math

import numpy as np
import pytest

from rfid_core.sensor_model import DEFAULT_LEVELS, range_table_for_levels
from rfid_mpc_planner import approach as approach_module
from rfid_mpc_planner.approach import (
    Approach,
    ApproachSettings,
    ARRIVED,
    check_estimate,
    check_stop_radius,
    guard_edges,
    NOT_FOUND,
    plan_poses,
    PlannerEstimate,
    safe_command,
)
from rfid_mpc_planner.config import MpcConfig, with_model_edges
from rfid_mpc_planner.mpc import Plan
from rfid_mpc_planner.search import SearchConfig, SearchPolicy

CONFIG = MpcConfig(mode='paper')
SETTINGS = ApproachSettings()


def _decide(r, b=0.0, sr=0.0, sb=0.0, eps=None, config=CONFIG, settings=SETTINGS):
    return Approach().decide(PlannerEstimate(True, r, b, sr, sb), config, settings, eps)


@pytest.mark.parametrize('estimate, reason', [
    (PlannerEstimate(True, math.nan, 0.0), 'non-finite'),
    (PlannerEstimate(True, 1.0, math.inf), 'non-finite'),
    (PlannerEstimate(True, 1.0, 0.0, math.nan, 0.0), 'non-finite'),
    (PlannerEstimate(True, -0.1, 0.0), 'negative'),
    (PlannerEstimate(True, 1.0, 0.0, -0.1, 0.0), 'negative'),
    (PlannerEstimate(True, 1.0, 4.0), 'bearing'),
    (PlannerEstimate(1, 1.0, 0.0), 'bool'),
])
def test_bad_estimates_are_refused(estimate, reason):
    assert reason in check_estimate(estimate)


def test_a_not_found_estimate_carries_no_numbers():
    assert check_estimate(PlannerEstimate(False)) is None
    assert check_estimate(PlannerEstimate(True, 1.0, -math.pi)) is None


def test_a_bad_estimate_given_anyway_stops_rather_than_moves():
    d = Approach().decide(PlannerEstimate(True, math.nan, 0.0), CONFIG, SETTINGS)
    assert d.stop and d.done and not d.success and 'fail' in d.reason


@pytest.mark.parametrize('radius, ok', [
    (0.0, True), (-1.0, False), (-1e-9, False), (0.5, True), (10.0, True),
    (0.15, False), (0.1, False), (10.5, False), (math.nan, False), (math.inf, False),
    (-math.inf, False), (True, False),
])
def test_stop_radius_is_finite_and_beyond_the_standoff(radius, ok):
    assert (check_stop_radius(radius, CONFIG) is None) is ok


def test_confident_inside_eps_is_arrival():
    d = _decide(0.2, 0.3, sr=0.1)
    assert d.stop and d.done and d.success and d.reason == ARRIVED


def test_inside_eps_but_unsure_steps_straight_toward_the_standoff():
    d = _decide(0.28, 0.2, sr=0.1)
    assert not d.stop
    # safe = 0.28 - 0.1 - 0.1; the share alpha of (0.28 - 0.15) is smaller
    assert d.plan.headings[0] == pytest.approx(0.2)
    assert d.plan.distances[0] == pytest.approx(0.5 * (0.28 - 0.15))
    assert d.plan.distances[1] == 0.0


def test_inside_eps_with_no_safe_step_left_counts_as_arrived():
    d = _decide(0.25, 0.0, sr=0.15)   # safe = max(0, 0.25 - 0.15 - 0.1) = 0
    assert d.stop and d.success and d.reason == ARRIVED


def test_far_away_the_first_window_heads_at_the_tag_and_stops_short_of_it():
    r, b = 2.0, 0.4
    d = _decide(r, b, sr=0.05, sb=0.1)
    assert not d.stop and not d.clamped and not d.search
    heading, distance = d.plan.headings[0], d.plan.distances[0]
    # A sharp estimate far away: turn to it and drive within the window's reach ...
    assert heading == pytest.approx(b, abs=1e-6)
    assert 0.0 < distance <= CONFIG.max_speed * CONFIG.window + 1e-9
    # ... to where the tag is nearer, still ahead, and outside the stop radius (the window
    # ends where the plan predicts it, by the geometry of a turn then a straight drive).
    x = r * math.cos(b) - distance * math.cos(heading)
    y = r * math.sin(b) - distance * math.sin(heading)
    after = math.hypot(x, y)
    assert CONFIG.eps < after < r - 0.5
    assert d.plan.predicted[0] == pytest.approx((after, math.atan2(y, x) - heading), abs=1e-6)


def test_a_vague_estimate_clamps_the_window_to_its_near_edge():
    d = _decide(2.0, 0.0, sr=1.5)
    assert not d.stop and d.clamped
    assert d.plan.distances[0] == pytest.approx(2.0 - 1.5 - 0.1)


def test_a_larger_stop_radius_ends_the_approach_earlier():
    assert not _decide(0.45).stop
    d = _decide(0.45, eps=0.5)
    assert d.stop and d.success


def test_planning_errors_end_the_approach_with_a_failure(monkeypatch):
    def broken(*_args):
        raise ValueError('no solution')
    monkeypatch.setattr(approach_module, 'plan', broken)
    d = _decide(2.0)
    assert d.stop and d.done and not d.success
    assert d.reason == 'planning failed: no solution'


@pytest.mark.parametrize('bad', [
    Plan((math.nan, 0.0), (1.0, 0.0), 0.0, (), False),
    Plan((0.0, 0.0), (math.inf, 0.0), 0.0, (), False),
    Plan((0.0, 0.0), (-0.5, 0.0), 0.0, (), False),
    Plan((0.0, 0.0), (0.5, 0.0), math.nan, (), False),
])
def test_an_unsafe_plan_is_never_commanded(monkeypatch, bad):
    monkeypatch.setattr(approach_module, 'plan', lambda *_args: bad)
    d = _decide(2.0)
    assert d.stop and not d.success and 'fail' in d.reason and d.plan is None


def test_headings_beyond_pi_are_clipped():
    monkey = Plan((3.5, -4.0), (0.5, 0.5), 0.0, (), False)
    d = Approach._checked(monkey)
    assert d.plan.headings == (math.pi, -math.pi)


@pytest.mark.parametrize('mode', ['paper', 'free', 'robust'])
def test_every_command_is_finite_and_never_past_the_near_edge(mode):
    rng = np.random.default_rng(7)
    config = MpcConfig(mode=mode)
    for _ in range(60):
        r = float(rng.uniform(0.0, 5.0))
        sr = float(rng.uniform(0.0, 1.0))
        est = PlannerEstimate(True, r, float(rng.uniform(-math.pi, math.pi)), sr,
                       float(rng.uniform(0.0, 0.5)))
        d = Approach().decide(est, config, SETTINGS)
        if d.stop:
            assert d.success and d.reason == ARRIVED
            assert r < config.eps
            continue
        for h, dist in zip(d.plan.headings, d.plan.distances, strict=True):
            assert safe_command(h, dist) is None
        assert d.plan.distances[0] <= max(0.0, r - sr - config.min_distance) + 1e-9


def test_a_missed_tag_drives_the_search_then_fails_with_a_reason():
    config = SearchConfig(leg=0.5, max_legs=1, max_steps=10, max_travel=4.0)
    policy = Approach(SearchPolicy(config))
    reference = SearchPolicy(config)
    decisions = [policy.decide(PlannerEstimate(False), CONFIG, SETTINGS) for _ in range(4)]
    for d in decisions[:3]:
        step = reference.next(False)
        assert not d.stop and d.search
        assert d.plan.headings == (step.heading, 0.0)
        assert d.plan.distances == (step.distance, 0.0)
    assert [d.plan.distances[0] for d in decisions[:3]] == [0.0, 0.5, 0.0]
    last = decisions[3]
    assert last.stop and last.done and not last.success
    assert last.reason == NOT_FOUND and 'search legs' in last.detail


def test_a_search_leg_drives_no_further_than_a_tag_heard_at_no_level_can_be():
    # Heard at no level, the tag is beyond guard_factor of the top level's range (the
    # guard's edges): no leg drives further than that less the clearance, in equal steps.
    model = range_table_for_levels(DEFAULT_LEVELS)
    active = with_model_edges(MpcConfig(mode='active'), model)
    bound = SETTINGS.guard_factor * guard_edges(active)[-1] - SETTINGS.guard_clearance
    config = SearchConfig(leg=3.0, max_legs=1, max_steps=20, max_travel=10.0)
    guarded = Approach(SearchPolicy(config))
    drives = [d.plan.distances[0] for d in
              (guarded.decide(PlannerEstimate(False), active, SETTINGS) for _ in range(8))
              if not d.stop]
    legs = [x for x in drives if x > 0.0]
    n = math.ceil(3.0 / bound)
    assert legs == pytest.approx([3.0 / n] * n) and max(legs) <= bound
    # Without the guard the leg is driven in one.
    free = Approach(SearchPolicy(config))
    unguarded = replace(SETTINGS, guard_factor=0.0)
    drives = [free.decide(PlannerEstimate(False), active, unguarded).plan.distances[0]
              for _ in range(2)]
    assert drives == [0.0, 3.0]


def test_finding_the_tag_resets_the_search():
    policy = Approach()
    first = policy.decide(PlannerEstimate(False), CONFIG, SETTINGS)
    policy.decide(PlannerEstimate(False), CONFIG, SETTINGS)   # a leg
    assert policy.search.steps == 2
    policy.decide(PlannerEstimate(True, 2.0, 0.0), CONFIG, SETTINGS)
    assert policy.search.steps == 0
    again = policy.decide(PlannerEstimate(False), CONFIG, SETTINGS)
    assert again.plan.headings == first.plan.headings
    assert again.plan.distances == (0.0, 0.0)


def test_plan_poses_follow_turn_then_drive():
    poses = plan_poses(Plan((math.pi / 2, -math.pi / 2), (1.0, 2.0), 0.0, (), False))
    assert poses[0] == (0.0, 0.0, 0.0)
    assert poses[1] == pytest.approx((0.0, 1.0, math.pi / 2))
    assert poses[2] == pytest.approx((2.0, 1.0, 0.0))


@pytest.mark.parametrize('field', ['arrival_confidence', 'safety_sigma', 'min_step'])
@pytest.mark.parametrize('bad', [-0.1, math.nan, math.inf, True, '1'])
def test_settings_are_validated(field, bad):
    with pytest.raises(ValueError, match=field):
        ApproachSettings(**{field: bad})


def test_the_lower_range_bound_clamps_windows_when_asked_to():
    config = MpcConfig(mode='active')
    est = PlannerEstimate(True, 2.0, 0.0, 0.02, 0.02, range_lower=0.9)
    free = Approach().decide(est, config, ApproachSettings(use_range_lower=False))
    assert free.plan.distances[0] == pytest.approx(2.0 - config.standoff)
    assert ApproachSettings().use_range_lower  # the default
    bounded = Approach().decide(est, config, ApproachSettings(use_range_lower=True))
    assert bounded.clamped
    assert bounded.plan.distances[0] == pytest.approx(0.9 - config.min_distance)


def test_a_lower_bound_that_leaves_no_room_outside_eps_creeps_instead_of_stalling():
    config = MpcConfig(mode='active')
    settings = ApproachSettings(use_range_lower=True, creep=0.07)
    d = Approach().decide(PlannerEstimate(True, 0.8, 0.0, 0.05, 0.05, range_lower=0.05), config,
                          settings)
    assert not d.stop
    assert d.plan.distances[0] == pytest.approx(0.07)


@pytest.mark.parametrize('lower', [math.inf, -0.1, 2.5])
def test_an_impossible_lower_bound_is_refused(lower):
    d = Approach().decide(PlannerEstimate(True, 2.0, 0.0, 0.1, 0.1, range_lower=lower), CONFIG,
                          SETTINGS)
    assert d.stop and d.done and not d.success
    assert 'range_lower' in d.reason
