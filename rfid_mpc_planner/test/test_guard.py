"""The approach's guard: no window drives into where the reads allow the tag to be."""

from __future__ import annotations

from dataclasses import replace
import math

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from rfid_core.sensor_model import DEFAULT_LEVELS, range_table_for_levels
from rfid_mpc_planner.approach import (
    Approach,
    ApproachSettings,
    blind_bound,
    clean_code,
    clearance,
    confirmed,
    guard_edges,
    lowest_heard,
    Outcome,
    PlannerEstimate,
    reads_lower,
    reads_upper,
    TRAVEL_MARGIN,
)
from rfid_mpc_planner.config import about_centre, MpcConfig, with_model_edges

MODEL = range_table_for_levels(DEFAULT_LEVELS)
ACTIVE = with_model_edges(MpcConfig(mode='active'), MODEL)
N_ANGLES = len(ACTIVE.scan_angles)
N_LEVELS = len(ACTIVE.probe_edges)
AHEAD = min(range(N_ANGLES), key=lambda j: abs(ACTIVE.scan_angles[j]))
SETTINGS = ApproachSettings()
UNGUARDED = replace(SETTINGS, guard_factor=0.0)
BODY = replace(SETTINGS, guard_body=True)
ALL = tuple(range(N_ANGLES))
EDGES = guard_edges(ACTIVE)
F, C = SETTINGS.guard_factor, SETTINGS.guard_clearance
# Outside the scan angles: the robot only turns, and the look is remembered.
ASIDE = 1.3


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
        SETTINGS.guard_factor * guard_edges(ACTIVE)[-1]) == blind_bound(ACTIVE, SETTINGS)
    assert blind_bound(ACTIVE, UNGUARDED) == math.inf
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


def test_the_clearance_is_measured_from_the_footprint_with_guard_body():
    assert clearance(ACTIVE, SETTINGS) == SETTINGS.guard_clearance
    body = replace(ACTIVE, footprint_radius=0.2)
    assert clearance(body, SETTINGS) == SETTINGS.guard_clearance
    assert clearance(body, BODY) == pytest.approx(SETTINGS.guard_clearance + 0.2)


def test_an_antenna_on_the_front_edge_leaves_the_body_little_clearance_of_its_own():
    # The reads bound the tag's distance from the antenna; a tag within the scan's angles of
    # an antenna on the footprint's front edge is at most R (1 - cos 45 deg) nearer the body.
    cone = max(abs(a) for a in ACTIVE.scan_angles)
    assert cone == pytest.approx(math.pi / 4)
    edge = replace(ACTIVE, footprint_radius=0.17, antenna_x=0.17)
    assert clearance(edge, BODY) == pytest.approx(
        SETTINGS.guard_clearance + 0.17 * (1.0 - math.cos(cone)))
    inside = replace(ACTIVE, footprint_radius=0.17, antenna_x=0.08)
    assert clearance(inside, BODY) == pytest.approx(
        SETTINGS.guard_clearance + 0.17 - 0.08 * math.cos(cone))
    # off the axis or turned: the whole radius, as for an antenna anywhere on the body
    for mount in ({'antenna_y': 0.05}, {'antenna_yaw': 0.3}, {'antenna_x': -0.1}):
        assert clearance(replace(inside, **mount), BODY) == pytest.approx(
            SETTINGS.guard_clearance + 0.17)
    # so the body steps nearly as a point robot does where the reads bound the tag, and
    # further than with the antenna at its centre
    est = _wrong(0.9, _code(3))
    point = _step(Approach().decide(est, ACTIVE, BODY))
    front = _step(Approach().decide(est, edge, BODY))
    centre = _step(Approach().decide(est, replace(edge, antenna_x=0.0), BODY))
    assert point - front == pytest.approx(0.17 * (1.0 - math.cos(cone)))
    assert point - centre == pytest.approx(0.17)


def test_a_level_confirms_only_where_its_range_from_the_antenna_is_inside_eps():
    # eps is from the edge: 0.47 m from the centre of a 0.17 m body. An antenna at the centre
    # hears the 0.354 m level inside it; one on the front edge puts that tag up to 0.52 m
    # from the centre, outside: only the 0.25 m level confirms there.
    centre = replace(ACTIVE, footprint_radius=0.17)
    edge = replace(centre, antenna_x=0.17)
    assert confirmed(_wrong(0.4, _code(1)), about_centre(centre))
    assert not confirmed(_wrong(0.4, _code(1)), about_centre(edge))
    assert confirmed(_wrong(0.4, _code(0)), about_centre(edge))


@settings(max_examples=200, deadline=None)
@given(lowest=st.integers(-1, N_LEVELS - 1), r=st.floats(0.05, 5.0),
       sr=st.floats(0.0, 0.3), radius=st.floats(0.01, 0.4))
def test_with_guard_body_no_window_brings_the_edge_within_the_clearance(lowest, r, sr,
                                                                         radius):
    # The reads bound the tag's range from the antenna at the base's centre; the body
    # reaches radius further. Heard nowhere, the window is a search leg under the same bound.
    body = replace(ACTIVE, footprint_radius=radius)
    code = _code(lowest) if lowest >= 0 else (False,) * (N_LEVELS * N_ANGLES)
    est = replace(_wrong(r, code, sr=sr), found=lowest >= 0)
    bound = reads_lower(lowest_heard(est, body), 0.0, body, SETTINGS)
    d = Approach().decide(est, body, BODY)
    if not d.stop:
        assert d.plan.distances[0] <= max(0.0, bound - SETTINGS.guard_clearance - radius) + 1e-9


def test_the_upper_bound_is_the_level_range_over_the_factor():
    for level in range(N_LEVELS):
        assert reads_upper(level, ACTIVE, SETTINGS) == pytest.approx(EDGES[level] / F)
    assert reads_upper(-1, ACTIVE, SETTINGS) == math.inf
    assert reads_upper(None, ACTIVE, SETTINGS) == math.inf
    assert reads_upper(2, ACTIVE, UNGUARDED) == math.inf


def test_a_clean_code_has_no_gap_and_no_lone_read():
    assert clean_code(_wrong(0.6, _code(3, ALL)), ACTIVE)
    assert clean_code(_wrong(0.6, _code(3, (0, 1))), ACTIVE)  # an angle whose beam missed
    gap = list(_code(3, ALL))
    gap[5 * N_ANGLES + 1] = False  # level 5 missed straight ahead, levels 3, 4, 6, 7 heard
    assert not clean_code(_wrong(0.6, tuple(gap)), ACTIVE)
    lone = list(_code(5, ALL))
    lone[0] = True
    assert not clean_code(_wrong(0.6, tuple(lone)), ACTIVE)
    assert not clean_code(_wrong(0.6, (False,) * (N_LEVELS * N_ANGLES)), ACTIVE)
    assert not clean_code(_wrong(0.6, ()), ACTIVE)


def test_a_look_that_heard_the_tag_nearer_bounds_the_next_one():
    # Heard at the lowest level, then (standing, a fade later) only from level 2: the first
    # look says the tag may be anywhere near, so no step, whatever the second says.
    a = Approach()
    assert _step(a.decide(_wrong(0.6, _code(0, (0,)), b=ASIDE), ACTIVE, SETTINGS)) == 0.0
    assert _step(a.decide(_wrong(0.6, _code(2)), ACTIVE, SETTINGS)) == 0.0
    # without the memory the second look alone allows F * edge 1 - C
    alone = _step(Approach().decide(_wrong(0.6, _code(2)), ACTIVE, SETTINGS))
    assert alone == pytest.approx(F * EDGES[1] - C)


def test_the_remembered_bound_shrinks_by_the_path_driven_and_slows_the_robot():
    # Look 1 hears from level 3 (beyond F * edge 2), the robot drives s; look 2 hears only
    # from level 5: the bound is min(F * edge 4, F * edge 2 - (1 + margin) s) - C, and the
    # reads disagree, so the window is half that (at least guard_slow_step).
    a = Approach()
    first = _step(a.decide(_wrong(0.62, _code(3)), ACTIVE, SETTINGS))
    assert first == pytest.approx(F * EDGES[2] - C)
    bound = min(F * EDGES[4], F * EDGES[2] - (1.0 + TRAVEL_MARGIN) * first) - C
    assert bound < 0.0  # the robot drove up to that look's bound: nothing is left
    assert _step(a.decide(_wrong(1.5, _code(5)), ACTIVE, SETTINGS)) == 0.0
    # the same after a turn only: F * edge 2 - C, halved by the slow-down
    a = Approach()
    assert _step(a.decide(_wrong(0.62, _code(3), b=ASIDE), ACTIVE, SETTINGS)) == 0.0
    step = _step(a.decide(_wrong(1.5, _code(5)), ACTIVE, SETTINGS))
    expected = F * EDGES[2] - C
    assert step == pytest.approx(max(SETTINGS.guard_slow_step, 0.5 * expected))
    # looks older than guard_memory are forgotten
    a = Approach()
    a.decide(_wrong(0.62, _code(3), b=ASIDE), ACTIVE, SETTINGS)
    for _ in range(SETTINGS.guard_memory):
        a.decide(_wrong(1.5, _code(5), b=ASIDE), ACTIVE, SETTINGS)
    assert _step(a.decide(_wrong(1.5, _code(5)), ACTIVE, SETTINGS)) == pytest.approx(
        F * EDGES[4] - C)


def test_a_belief_beyond_where_the_lowest_level_heard_reaches_slows_the_robot():
    # Heard from level 2 (within edge 2 / F = 1 m); the belief says 1.4 m: half the window.
    step = _step(Approach().decide(_wrong(1.4, _code(2)), ACTIVE, SETTINGS))
    assert step == pytest.approx(max(SETTINGS.guard_slow_step, 0.5 * (F * EDGES[1] - C)))
    # within reach of that level: the whole window the reads allow
    step = _step(Approach().decide(_wrong(0.9, _code(2)), ACTIVE, SETTINGS))
    assert step == pytest.approx(F * EDGES[1] - C)


def test_clean_looks_that_agree_with_the_belief_take_the_agree_factor():
    # Two clean looks (the first only turns), the belief between edges 2 and 3 where the
    # reads put the tag: the bound is guard_agree_factor * edge 2 - C.
    agree = SETTINGS.guard_agree_factor
    a = Approach()
    a.decide(_wrong(0.62, _code(3, ALL), b=ASIDE), ACTIVE, SETTINGS)
    assert _step(a.decide(_wrong(0.62, _code(3, ALL), sr=0.01), ACTIVE, SETTINGS)) == \
        pytest.approx(agree * EDGES[2] - C)
    # the first look of an approach, a belief outside the band, a scan of this approach with
    # a gap, or the table's top levels (not the link budget's): guard_factor
    assert _step(Approach().decide(_wrong(0.62, _code(3, ALL), sr=0.01), ACTIVE, SETTINGS)) \
        == pytest.approx(F * EDGES[2] - C)
    a = Approach()
    a.decide(_wrong(0.62, _code(3, ALL), b=ASIDE), ACTIVE, SETTINGS)
    assert _step(a.decide(_wrong(0.9, _code(3, ALL)), ACTIVE, SETTINGS)) == pytest.approx(
        F * EDGES[2] - C)
    gap = list(_code(3, ALL))
    gap[5 * N_ANGLES] = False
    a = Approach()
    a.decide(_wrong(0.62, tuple(gap), b=ASIDE), ACTIVE, SETTINGS)
    assert _step(a.decide(_wrong(0.62, _code(3, ALL), sr=0.01), ACTIVE, SETTINGS)) == \
        pytest.approx(F * EDGES[2] - C)
    a = Approach()
    a.decide(_wrong(2.5, _code(6, ALL), b=ASIDE), ACTIVE, SETTINGS)
    assert _step(a.decide(_wrong(1.9, _code(6, ALL)), ACTIVE, SETTINGS)) == pytest.approx(
        F * EDGES[5] - C)


@settings(max_examples=200, deadline=None)
@given(first=st.integers(-1, N_LEVELS - 1), lowest=st.integers(-1, N_LEVELS - 1),
       r=st.floats(0.05, 5.0), sr=st.floats(0.0, 0.3), aside=st.booleans())
def test_no_window_is_longer_than_its_closed_form(first, lowest, r, sr, aside):
    # After any look, a window is at most the least of: this scan's bound (the agree factor
    # only for a clean code with the belief in its band), the remembered look's bound less
    # the path since (when it heard nearer), less the clearance.
    def code(level):
        return _code(level, ALL) if level >= 0 else (False,) * (N_LEVELS * N_ANGLES)

    a = Approach()
    d0 = a.decide(_wrong(r, code(first), sr=sr, b=ASIDE if aside else 0.0), ACTIVE, SETTINGS)
    s = 0.0 if d0.stop else d0.plan.distances[0]
    d = a.decide(_wrong(r, code(lowest), sr=sr), ACTIVE, SETTINGS)
    if d.stop:
        return
    factor = max(F, SETTINGS.guard_agree_factor)
    bound = reads_lower(lowest, 0.0, ACTIVE, SETTINGS, factor)
    rank = N_LEVELS if lowest < 0 else lowest
    if 0 <= first < rank:
        bound = min(bound, reads_lower(first, 0.0, ACTIVE, SETTINGS)
                    - (1.0 + TRAVEL_MARGIN) * s)
    assert d.plan.distances[0] <= max(0.0, bound - C) + 1e-9


def test_the_belief_alone_never_arrives_with_the_guard():
    # Inside eps by the belief, heard straight ahead only from level 2 (0.5 m): however many
    # looks, no arrival; heard at the lowest level (a side angle) after the tries, it may.
    est = _wrong(0.2, _code(2), sr=0.01)
    a = Approach()
    assert not any(a.decide(est, ACTIVE, SETTINGS).stop
                   for _ in range(SETTINGS.confirm_tries + 3))
    a = Approach()
    for _ in range(SETTINGS.confirm_tries):
        a.decide(est, ACTIVE, SETTINGS)
    d = a.decide(_wrong(0.2, _code(0, (0,)), sr=0.01), ACTIVE, SETTINGS)
    assert d.stop and d.outcome is Outcome.ARRIVED


def test_the_readers_word_is_on_the_models_ranges_not_a_learnt_scale():
    # A learnt scale of 0.7 puts level 1 (0.354 m) at 0.25 m, inside eps; the model's range is
    # not: heard there straight ahead, no arrival on that look.
    est = _wrong(0.2, _code(1), sr=0.01, range_scale=0.7, range_scale_stddev=0.01)
    assert not Approach().decide(est, ACTIVE, SETTINGS).stop
    heard = _wrong(0.2, _code(0), sr=0.01, range_scale=0.7, range_scale_stddev=0.01)
    assert Approach().decide(heard, ACTIVE, SETTINGS).outcome is Outcome.ARRIVED


def test_where_guard_body_leaves_no_step_the_robot_turns_and_says_so():
    # Heard lowest at the third level (missed at 0.354 m): the reads put the tag beyond
    # 0.177 m of the antenna. A point robot steps; a 0.17 m body, whose edge with its
    # clearance reaches 0.22 m, only turns to the estimate and looks again.
    est = _wrong(0.8, _code(2), sr=0.05, b=0.3)
    point = Approach().decide(est, ACTIVE, SETTINGS)
    assert _step(point) > 0.0 and not point.blocked
    body = Approach().decide(est, replace(ACTIVE, footprint_radius=0.17), BODY)
    assert _step(body) == 0.0 and body.blocked
    assert body.plan.headings[0] == pytest.approx(0.3)


def test_where_the_lowest_level_cannot_reach_the_stand_off_the_belief_decides():
    # Inside eps by the belief, heard only from level 2. From an antenna at the centre the
    # stand-off (0.15 m ahead) is inside the lowest level's 0.25 m: the belief alone never
    # arrives. From one 0.25 m to the left, a tag at the stand-off is 0.29 m away, beyond
    # what the lowest level can hear: the rule could never be met, so the belief decides.
    est = _wrong(0.2, _code(2), sr=0.01)
    assert not Approach().decide(est, ACTIVE, SETTINGS).stop
    aside = replace(ACTIVE, antenna_y=0.25)
    assert math.hypot(aside.standoff, 0.25) > aside.probe_edges[0]
    assert Approach().decide(est, aside, SETTINGS).outcome is Outcome.ARRIVED
    # 0.15 m to the left, 0.21 m from the stand-off: the lowest level must hear it still
    assert not Approach().decide(est, replace(ACTIVE, antenna_y=0.15), SETTINGS).stop


def test_a_vague_belief_heard_at_no_level_drives_what_the_reads_allow():
    # A belief spread over the room (its near edge at the robot) and scans that hear the tag
    # at no level: the reads put it beyond F * the top level's range. Waiting on the belief
    # would turn in place for good; after guard_silent_looks such looks from one spot the
    # window drives the reads' bound instead.
    silent = (False,) * (N_LEVELS * N_ANGLES)
    vague = PlannerEstimate(True, 1.7, 0.0, 1.86, 0.5, range_lower=0.44, code=silent)
    assert SETTINGS.guard_silent_looks == 2
    a = Approach()
    assert _step(a.decide(vague, ACTIVE, SETTINGS)) == 0.0  # one silent look: a fade?
    step = _step(a.decide(vague, ACTIVE, SETTINGS))
    assert 1.0 < step <= blind_bound(ACTIVE, SETTINGS) - C + 1e-9
    # having driven, the robot counts its silent looks afresh
    assert _step(a.decide(vague, ACTIVE, SETTINGS)) == 0.0
    # 0: the belief's near edge keeps the robot where it is
    never = replace(SETTINGS, guard_silent_looks=0)
    a = Approach()
    assert all(_step(a.decide(vague, ACTIVE, never)) == 0.0 for _ in range(5))
    # a look that heard the tag nearer still bounds it (the reads disagree: slowed)
    a = Approach()
    assert _step(a.decide(_wrong(0.6, _code(2), b=ASIDE), ACTIVE, SETTINGS)) == 0.0
    assert _step(a.decide(vague, ACTIVE, SETTINGS)) == 0.0
    remembered = F * EDGES[1] - C
    assert _step(a.decide(vague, ACTIVE, SETTINGS)) == pytest.approx(
        max(SETTINGS.guard_slow_step, 0.5 * remembered))
    # heard somewhere, the belief's near edge keeps its say
    a = Approach()
    heard = replace(vague, code=_code(6))
    assert all(_step(a.decide(heard, ACTIVE, SETTINGS)) == 0.0 for _ in range(3))
