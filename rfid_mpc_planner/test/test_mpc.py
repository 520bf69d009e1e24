"""Tests of the planner core: configuration, well-posedness, exactness against brute force."""

from __future__ import annotations

from dataclasses import replace
import math

import numpy as np
import pytest

from rfid_core.kinematics import relative_after
from rfid_mpc_planner.config import extend_weights, MpcConfig
from rfid_mpc_planner.mpc import cost, Plan, plan, probe_distance, reference_solve, split_distances


def _tol(reference: float) -> float:
    return max(1e-9, 1e-6 * abs(reference))


def _random_config(rng: np.random.Generator, mode: str = 'paper', horizon: int = 2) -> MpcConfig:
    standoff = float(rng.uniform(0.0, 0.25))
    return MpcConfig(
        mode=mode, alpha=float(rng.uniform(0.05, 0.95)), horizon=horizon,
        standoff=standoff, min_distance=float(rng.uniform(0.0, standoff)),
        w_theta=tuple(float(w) for w in rng.uniform(0.0, 2.0, horizon)),
        w_r=tuple(float(w) for w in rng.uniform(0.0, 2.0, horizon)),
        max_turn=float(rng.uniform(0.2, math.pi)), gate_heading=bool(rng.integers(2)))


# --- configuration -------------------------------------------------------------------------

@pytest.mark.parametrize('kwargs', [
    {'mode': 'fast'}, {'alpha': 1.5}, {'alpha': -0.1}, {'alpha': math.nan}, {'alpha': '0.5'},
    {'alpha': True}, {'eps': 0.0}, {'eps': math.inf}, {'standoff': 0.30}, {'standoff': -0.01},
    {'horizon': 1}, {'horizon': 2.0}, {'horizon': True}, {'w_theta': (1.0,)},
    {'w_r': (0.0, -1.0)}, {'w_r': 'ab'}, {'w_theta': (1.0, math.nan)}, {'window': 0.0},
    {'max_speed': -0.2}, {'max_turn': 4.0}, {'max_turn': 0.0},
    {'mode': 'free', 'min_distance': 0.2},
    {'min_distance': -0.1}, {'gate_heading': 1}, {'scenario_sigma': -1.0},
])
def test_config_rejects_bad_values(kwargs):
    with pytest.raises(ValueError):
        MpcConfig(**kwargs)


def test_config_defaults_are_the_papers():
    config = MpcConfig(mode='paper')
    assert config.eps == pytest.approx(0.30)
    assert config.w_r[0] == 0.0
    assert config.standoff < config.eps
    assert config.max_distance == pytest.approx(2.0)


def test_config_accepts_lists_and_stays_hashable():
    config = MpcConfig(mode='paper', w_theta=[1.0, 2.0], w_r=[0.0, 1.0])
    assert config.w_theta == (1.0, 2.0)
    hash(config)


def test_extend_weights_pads_and_keeps_the_terminal_weight():
    assert extend_weights((0.0, 1.0), 4) == (0.0, 1.0, 1.0, 1.0)
    assert extend_weights((0.0, 0.5, 2.0), 2) == (0.0, 2.0)
    with pytest.raises(ValueError):
        extend_weights((), 2)
    with pytest.raises(ValueError):
        extend_weights((1.0,), 0)


def test_with_horizon_gives_a_valid_longer_config():
    config = MpcConfig(mode='paper').with_horizon(4)
    assert config.horizon == 4 and len(config.w_theta) == 4 and len(config.w_r) == 4
    result = plan(2.0, 0.4, config)
    assert len(result.headings) == 4 and len(result.predicted) == 4


# --- inputs ------------------------------------------------------------------------------

@pytest.mark.parametrize('r, bearing', [
    (math.nan, 0.0), (1.0, math.inf), (-0.5, 0.0), ('1.0', 0.0), (None, 0.0), (1.0, True)])
def test_plan_rejects_bad_state(r, bearing):
    with pytest.raises(ValueError):
        plan(r, bearing, MpcConfig(mode='paper'))


def test_plan_rejects_bad_stddev_and_config():
    with pytest.raises(ValueError):
        plan(1.0, 0.0, MpcConfig(mode='paper'), range_stddev=-0.1)
    with pytest.raises(ValueError):
        plan(1.0, 0.0, MpcConfig(mode='paper'), bearing_stddev=math.nan)
    with pytest.raises(ValueError):
        plan(1.0, 0.0, {'mode': 'paper'})


def test_inside_the_stop_circle_is_arrived_with_zero_controls():
    for mode in ('paper', 'free', 'robust'):
        result = plan(0.29, 1.0, MpcConfig(mode=mode))
        assert result.arrived
        assert result.headings == (0.0, 0.0) and result.distances == (0.0, 0.0)
    assert not plan(0.30, 1.0, MpcConfig(mode='paper')).arrived


@pytest.mark.parametrize('mode', ['paper', 'free', 'robust'])
@pytest.mark.parametrize('r, bearing', [
    (0.3, math.pi), (0.3, -math.pi), (1e6, 0.0), (5.0, 100.0), (0.31, 1e-300), (2.0, -3.1)])
def test_extreme_inputs_give_finite_plans(mode, r, bearing):
    result = plan(r, bearing, MpcConfig(mode=mode), 0.1, 0.1)
    values = result.headings + result.distances + (result.cost,)
    values += tuple(v for pair in result.predicted for v in pair)
    assert all(math.isfinite(v) for v in values)


def test_cost_is_vectorised_and_validated():
    config = MpcConfig(mode='paper')
    heads = np.zeros((5, 3, 2))
    dists = np.full((5, 3, 2), 0.5)
    out = cost(1.5, 0.2, heads, dists, config)
    assert out.shape == (5, 3)
    single = cost(1.5, 0.2, (0.2, 0.0), (0.5, 0.5), config)
    assert isinstance(single, float)
    with pytest.raises(ValueError):
        cost(1.5, 0.2, (0.0, 0.0, 0.0), (0.5, 0.5, 0.5), config)
    with pytest.raises(ValueError):
        cost(1.5, 0.2, (math.nan, 0.0), (0.5, 0.5), config)
    with pytest.raises(ValueError):
        cost(1.5, 0.2, ('a', 0.0), (0.5, 0.5), config)


def test_cost_matches_the_kinematics_by_hand():
    config = MpcConfig(mode='paper', w_theta=(0.7, 1.3), w_r=(0.4, 2.0))
    r, b, h, d = 2.0, 0.5, (0.1, -0.2), (0.6, 0.4)
    r1, b1 = relative_after(r, b, h[0], d[0])
    r2, b2 = relative_after(r1, b1, h[1], d[1])
    expected = 0.7 * abs(b1) + 0.4 * r1 + 1.3 * abs(b2) + 2.0 * r2
    assert cost(r, b, h, d, config) == pytest.approx(expected)
    # Inside the circle both terms of that window are off.
    near = cost(0.5, 0.0, (0.0, 0.0), (0.3, 0.0), config)
    assert near == 0.0


def test_free_mode_cost_marks_broken_limits_infinite():
    config = MpcConfig(mode='free', max_turn=1.0)
    assert cost(3.0, 0.0, (0.0, 0.0), (2.5, 0.0), config) == math.inf   # beyond max_speed
    assert cost(3.0, 0.0, (1.5, 0.0), (0.5, 0.0), config) == math.inf   # beyond max_turn
    # Driving through the tag breaks the clearance even though the end point is far.
    assert cost(1.0, 0.0, (0.0, 0.0), (2.0, 0.0), config) == math.inf
    assert math.isfinite(cost(1.0, 0.0, (0.0, 0.0), (0.8, 0.0), config))


# --- well-posedness ------------------------------------------------------------------------

def test_paper_split_applies_to_range_minus_standoff():
    config = MpcConfig(mode='paper', alpha=0.3)
    r = 1.92
    result = plan(r, 0.67, config)
    assert result.distances == pytest.approx((0.3 * (r - 0.15), 0.7 * (r - 0.15)))
    assert split_distances(r, config.with_horizon(3)) == pytest.approx(
        (0.3 * (r - 0.15), 0.35 * (r - 0.15), 0.35 * (r - 0.15)))


@pytest.mark.parametrize('r, bearing', [(1.92, 0.67), (1.58, -1.25), (0.5, 3.0), (3.0, -2.0)])
def test_paper_plan_aims_and_stops_at_the_standoff(r, bearing):
    result = plan(r, bearing, MpcConfig(mode='paper'))
    assert result.cost == pytest.approx(0.0, abs=1e-12)
    assert result.headings[0] == pytest.approx(bearing, abs=1e-12)
    assert result.headings[1] == 0.0   # tie-break: no needless turn inside the circle
    assert result.predicted[-1][0] == pytest.approx(0.15, abs=1e-9)


def _best_final_turn(r, bearing, first_heading, config, points=20001):
    h2 = np.linspace(-math.pi, math.pi, points)
    heads = np.stack([np.full_like(h2, first_heading), h2], axis=1)
    dists = np.broadcast_to(split_distances(r, config), heads.shape)
    return float(np.min(cost(r, bearing, heads, dists, config)))


def test_the_printed_problem_is_a_knife_edge_and_ours_is_not():
    r, bearing = math.hypot(1.5, 1.2), math.atan2(1.2, 1.5)
    error = math.radians(0.34)
    printed = MpcConfig(mode='paper', standoff=0.0, gate_heading=False)
    ours = MpcConfig(mode='paper')
    # A third of a degree on the first heading: no second heading can save the printed
    # problem, while ours pays only the small first-window bearing it caused.
    assert _best_final_turn(r, bearing, bearing + error, printed) > 1.0
    assert _best_final_turn(r, bearing, bearing + error, ours) < 0.05
    assert _best_final_turn(r, bearing, bearing, ours) == pytest.approx(0.0, abs=1e-12)


def test_tie_break_is_deterministic_and_prefers_no_turn():
    config = MpcConfig(mode='paper')
    first = plan(2.0, 0.0, config)
    assert first.headings == (0.0, 0.0)
    assert all(plan(2.0, 0.0, config) == first for _ in range(3))
    free = plan(2.0, 0.0, MpcConfig(mode='free'))
    assert free.headings == (0.0, 0.0)
    # Shortest total distance: stop at the stand-off, most of it in the first window.
    assert sum(free.distances) == pytest.approx(2.0 - 0.15, abs=1e-6)
    assert free.distances[0] == pytest.approx(1.85, abs=1e-6)


def test_free_mode_respects_its_limits():
    config = MpcConfig(mode='free', max_turn=0.8)
    for r, bearing in [(6.0, 0.3), (1.0, 2.5), (0.45, -1.0), (3.0, -3.0)]:
        result = plan(r, bearing, config)
        assert all(abs(h) <= 0.8 + 1e-12 for h in result.headings)
        assert all(0.0 <= d <= config.max_distance + 1e-12 for d in result.distances)
        assert all(rj >= config.min_distance - 1e-12 for rj, _ in result.predicted)
    far = plan(6.0, 0.3, config)
    assert far.distances == pytest.approx((2.0, 2.0))


# --- global optimality ---------------------------------------------------------------------

def test_solver_matches_dense_reference_paper_mode():
    rng = np.random.default_rng(20120101)
    worse = []
    for _ in range(200):
        config = _random_config(rng)
        r, bearing = float(rng.uniform(0.3, 4.0)), float(rng.uniform(-math.pi, math.pi))
        ours = plan(r, bearing, config).cost
        ref = reference_solve(r, bearing, config).cost
        if ours > ref + _tol(ref):
            worse.append((r, bearing, config, ours, ref))
    assert not worse


def test_solver_matches_dense_reference_free_mode():
    rng = np.random.default_rng(7)
    worse = []
    for _ in range(20):
        config = _random_config(rng, mode='free')
        r, bearing = float(rng.uniform(0.3, 5.0)), float(rng.uniform(-math.pi, math.pi))
        ours = plan(r, bearing, config).cost
        ref = reference_solve(r, bearing, config, resolution=math.radians(6.0),
                              distance_points=11).cost
        if ours > ref + _tol(ref):
            worse.append((r, bearing, config, ours, ref))
    assert not worse


def test_solver_matches_dense_reference_horizon_three():
    rng = np.random.default_rng(3)
    worse = []
    for _ in range(8):
        config = _random_config(rng, horizon=3)
        r, bearing = float(rng.uniform(0.3, 4.0)), float(rng.uniform(-math.pi, math.pi))
        ours = plan(r, bearing, config).cost
        ref = reference_solve(r, bearing, config, resolution=math.radians(4.0)).cost
        if ours > ref + _tol(ref):
            worse.append((r, bearing, config, ours, ref))
    assert not worse


def test_plan_cost_is_the_cost_of_its_controls():
    config = MpcConfig(mode='paper', w_r=(0.5, 1.0), max_turn=0.6)
    result = plan(2.5, 2.0, config)
    assert isinstance(result, Plan)
    assert result.cost == pytest.approx(
        cost(2.5, 2.0, result.headings, result.distances, config), abs=1e-12)
    # With the tag out of turning reach, the first heading must use the whole limit.
    assert result.headings[0] == pytest.approx(0.6)


@pytest.mark.parametrize('mode', ['paper', 'free', 'robust'])
def test_any_valid_input_gives_a_finite_plan_within_limits(mode):
    rng = np.random.default_rng(42)
    config = MpcConfig(mode=mode, max_turn=1.2)
    states = [(0.0, 0.0), (config.eps, math.pi), (50.0, -10.0)]
    states += [(float(rng.uniform(0.0, 50.0) ** rng.uniform(0.2, 1.0)),
                float(rng.uniform(-10.0, 10.0))) for _ in range(25)]
    for r, bearing in states:
        sr, sb = float(rng.uniform(0.0, 2.0)), float(rng.uniform(0.0, 2.0))
        result = plan(r, bearing, config, sr, sb)
        assert result.arrived == (r < config.eps)
        assert all(math.isfinite(v) for v in result.headings + result.distances)
        assert math.isfinite(result.cost)
        assert all(abs(h) <= 1.2 + 1e-12 for h in result.headings)
        assert all(d >= 0.0 for d in result.distances)
        if mode != 'paper':
            assert all(d <= config.max_distance + 1e-12 for d in result.distances)


# -- active mode ---------------------------------------------------------------------------

ACTIVE = MpcConfig(mode='active')


def test_a_vague_estimate_is_probed_with_the_longest_reachable_read_range():
    # 2.5 m +- 0.3: the 1 m edge needs a sharper estimate first, the 2 m one is in reach
    assert probe_distance(2.5, 0.3, ACTIVE) == pytest.approx(0.5)
    # sharp enough to cross the innermost edge: the longest probe, onto 1 m
    assert probe_distance(2.5, 0.1, ACTIVE) == pytest.approx(1.5)
    # only the innermost edge is in reach: it is used whatever the spread
    assert probe_distance(1.6, 0.3, ACTIVE) == pytest.approx(0.6)


def test_no_probe_for_a_sharp_estimate_or_without_an_edge_in_reach():
    assert probe_distance(2.5, ACTIVE.probe_sharp, ACTIVE) is None
    assert probe_distance(0.8, 0.3, ACTIVE) is None  # inside the innermost edge
    far = replace(ACTIVE, max_speed=0.01)  # 0.1 m per window: no edge within reach
    assert probe_distance(3.5, 0.3, far) is None


def test_active_mode_aims_at_the_estimate_and_drives_the_probe_or_to_the_standoff():
    p = plan(2.5, 0.4, ACTIVE, 0.3, 0.2)
    assert p.headings[0] == pytest.approx(0.4, abs=1e-6)
    assert p.distances[0] == pytest.approx(0.5)
    sharp = plan(1.5, -0.3, ACTIVE, 0.02, 0.02)
    assert sharp.headings[0] == pytest.approx(-0.3, abs=1e-6)
    assert sharp.distances[0] == pytest.approx(1.5 - ACTIVE.standoff)
    far = plan(6.0, 0.0, ACTIVE, 0.0, 0.0)
    assert max(far.distances) <= ACTIVE.max_distance + 1e-9


@pytest.mark.parametrize('edges', [(2.0, 1.0), (0.0, 1.0), (1.0, 1.0), (1.0, math.nan)])
def test_bad_probe_edges_are_refused(edges):
    with pytest.raises(ValueError, match='probe_edges'):
        MpcConfig(mode='active', probe_edges=edges)


def test_active_plans_are_within_the_limits_everywhere():
    rng = np.random.default_rng(3)
    for _ in range(500):
        r, b = rng.uniform(0.0, 12.0), rng.uniform(-math.pi, math.pi)
        p = plan(r, b, ACTIVE, rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0))
        assert all(0.0 <= d <= ACTIVE.max_distance + 1e-9 for d in p.distances)
        assert all(abs(h) <= ACTIVE.max_turn + 1e-9 for h in p.headings)
