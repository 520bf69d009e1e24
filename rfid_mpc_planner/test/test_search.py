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


def test_sequence_alternates_look_back_and_spiral_legs():
    config = SearchConfig(leg=0.5, max_legs=4, max_steps=50, max_travel=10.0)
    steps = _misses(SearchPolicy(config))
    moves = steps[:-1]
    # look back, leg, look back, leg, ... and a last look back where the last leg ended
    assert [s.distance == 0.0 for s in moves] == [True, False] * 4 + [True]
    assert [s.distance for s in moves[1::2]] == pytest.approx([0.5, 0.5, 1.0, 1.0])
    assert moves[1].heading == pytest.approx(0.0)   # first leg: straight on after turning
    # The legs' absolute directions make a square spiral.
    yaw, leg_dirs = 0.0, []
    for s in moves:
        yaw = wrap_angle(yaw + s.heading)
        if s.distance > 0.0:
            leg_dirs.append(yaw)
    turns = [wrap_angle(b - a) for a, b in zip(leg_dirs, leg_dirs[1:], strict=False)]
    assert turns == pytest.approx([math.pi / 2.0] * 3)


def test_pattern_budget_ends_in_failure_with_reason():
    config = SearchConfig(max_legs=3, max_steps=100, max_travel=100.0)
    steps = _misses(SearchPolicy(config))
    last = steps[-1]
    assert last.done and last.failed
    assert '3 search legs' in last.reason
    assert (last.heading, last.distance) == (0.0, 0.0)
    assert sum(1 for s in steps if s.distance > 0.0) == 3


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
