"""Tests of the search state machine: the sequence, the budgets, the reset."""

from __future__ import annotations

import math

import pytest

from rfid_core.units import wrap_angle
from rfid_mpc_planner.search import SearchConfig, SearchPolicy, SearchStep


def _misses(policy: SearchPolicy, limit: int = 200) -> list[SearchStep]:
    out = []
    for _ in range(limit):
        step = policy.next(False)
        out.append(step)
        if step.done:
            return out
    raise AssertionError('search did not end')


def test_first_miss_turns_round_without_driving():
    step = SearchPolicy().next(False)
    assert step.heading == pytest.approx(math.pi)
    assert step.distance == 0.0
    assert not step.done and not step.failed


def _drives(steps: list[SearchStep]) -> list[tuple[float, float]]:
    """(absolute direction, distance) of each drive, the yaw where the search began 0."""
    yaw, out = 0.0, []
    for s in steps:
        yaw = wrap_angle(yaw + s.heading)
        if s.distance > 0.0:
            out.append((yaw, s.distance))
    return out


def test_sequence_alternates_look_back_and_spiral_legs_a_first_leg_at_a_time():
    config = SearchConfig(leg=0.5, max_legs=4, max_steps=50, max_travel=10.0)
    steps = _misses(SearchPolicy(config))
    moves = steps[:-1]
    # Legs of 0.5, 0.5, 1, 1 m, each driven in steps of 0.5 m: look back, step, look back,
    # step, ... and a last look back where the last step ended.
    assert [s.distance == 0.0 for s in moves] == [True, False] * 6 + [True]
    drives = _drives(moves)
    assert [d for _, d in drives] == pytest.approx([0.5] * 6)
    # The first leg goes where the robot faced when the search began (it turns back from
    # the look back), the legs after it make a square spiral.
    assert abs(moves[1].heading) == pytest.approx(math.pi)
    directions = [wrap_angle(a) for a, _ in drives]
    expected = [0.0, math.pi / 2, math.pi, math.pi, -math.pi / 2, -math.pi / 2]
    assert [abs(wrap_angle(a - b)) for a, b in zip(directions, expected, strict=True)] == \
        pytest.approx([0.0] * 6, abs=1e-9)


def test_pattern_budget_ends_in_failure_with_reason():
    config = SearchConfig(leg=1.0, max_legs=3, max_steps=100, max_travel=100.0)
    steps = _misses(SearchPolicy(config))
    last = steps[-1]
    assert last.done and last.failed
    assert '3 search legs' in last.reason
    assert (last.heading, last.distance) == (0.0, 0.0)
    # 1 + 1 + 2 m, the last leg in two steps.
    assert [d for _, d in _drives(steps)] == pytest.approx([1.0, 1.0, 1.0, 1.0])


def test_a_drive_is_no_longer_than_the_reads_allow_and_a_leg_is_cut_in_equal_steps():
    policy = SearchPolicy(SearchConfig(leg=1.25, max_legs=1, max_steps=100))
    steps = []
    while not (step := policy.next(False, longest=0.5)).done:
        steps.append(step)
    # 1.25 m in steps of at most 0.5 m: three of 0.4167 m, no short remainder.
    assert [d for _, d in _drives(steps)] == pytest.approx([1.25 / 3] * 3)
    # Nothing allowed: the search turns and looks, and ends on its command budget.
    still = SearchPolicy(SearchConfig(max_steps=6))
    out = []
    while not (step := still.next(False, longest=0.0)).done:
        out.append(step)
    assert all(s.distance == 0.0 for s in out) and len(out) == 6
    assert '6 search commands' in step.reason


@pytest.mark.parametrize('longest', [-0.1, math.nan, '1', None])
def test_a_bad_bound_is_refused(longest):
    with pytest.raises(ValueError, match='longest'):
        SearchPolicy().next(False, longest)


def test_step_budget_bounds_the_number_of_commands():
    config = SearchConfig(max_legs=50, max_steps=5, max_travel=100.0)
    policy = SearchPolicy(config)
    steps = _misses(policy)
    assert len(steps) == 6 and policy.steps == 5
    assert steps[-1].failed and '5 search commands' in steps[-1].reason


def test_travel_budget_is_never_exceeded():
    config = SearchConfig(leg=0.7, max_legs=50, max_steps=1000, max_travel=2.0)
    policy = SearchPolicy(config)
    steps = _misses(policy)
    assert sum(s.distance for s in steps) <= 2.0
    assert policy.travelled <= 2.0
    assert steps[-1].failed and 'travel budget' in steps[-1].reason


def test_failure_is_sticky_until_found_or_reset():
    policy = SearchPolicy(SearchConfig(max_legs=0))
    policy.next(False)
    failed = policy.next(False)
    assert failed.failed
    assert policy.next(False) == failed
    policy.reset()
    assert not policy.next(False).done


def test_found_resets_and_a_later_loss_starts_again():
    policy = SearchPolicy()
    for _ in range(3):
        policy.next(False)
    found = policy.next(True)
    assert found.done and not found.failed and found.reason == 'found'
    assert policy.steps == 0 and policy.travelled == 0.0
    again = policy.next(False)   # lost mid-approach: the same sequence from the start
    assert again.heading == pytest.approx(math.pi) and again.distance == 0.0


@pytest.mark.parametrize('kwargs', [
    {'leg': 0.0}, {'leg': math.nan}, {'max_legs': -1}, {'max_legs': 2.5}, {'max_steps': True},
    {'max_travel': -1.0}, {'look_back': 0.0}, {'look_back': 4.0}, {'leg': '1'}])
def test_bad_config_is_rejected(kwargs):
    with pytest.raises(ValueError):
        SearchConfig(**kwargs)


def test_bad_inputs_are_rejected():
    with pytest.raises(ValueError):
        SearchPolicy().next(1)
    with pytest.raises(ValueError):
        SearchPolicy({'leg': 1.0})
