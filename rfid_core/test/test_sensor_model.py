from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.sensor_model import (
    LinkBudgetModel,
    model_from_params,
    RangeTableModel,
    ScanPlan,
)

# The paper's Table 1 written in its own order (12, 9, 6, 3 dB; each 45, 90, 135 deg),
# i.e. descending intensity and, since 45 deg is the robot's right, ascending REP 103 angle.
TABLE_1_PAPER_ORDER = [[1, 1, 1], [1, 1, 1], [1, 1, 1], [0, 1, 0]]
TABLE_1 = np.array(TABLE_1_PAPER_ORDER[::-1], dtype=bool)


def test_plan_read_order_is_angle_major_and_code_round_trips():
    plan = ScanPlan()
    order = plan.read_order()
    assert order[:4] == [(0, 0), (1, 0), (2, 0), (3, 0)]
    assert order[4] == (0, 1)
    assert sorted(order) == [(i, j) for i in range(4) for j in range(3)]
    reads = [i == 2 and j == 1 for i, j in order]
    code = plan.code_from_reads(reads)
    assert code.shape == (4, 3) and code.sum() == 1 and code[2, 1]
    flat = plan.flatten(code)
    assert flat.index(True) == 2 * 3 + 1
    np.testing.assert_array_equal(plan.unflatten(flat), code)


@pytest.mark.parametrize('kwargs', [
    {'intensities_db': (6.0, 3.0)},
    {'intensities_db': ()},
    {'intensities_db': (3.0, float('nan'))},
    {'angles': (0.0, 0.0)},
    {'angles': (-4.0, 0.0)},
    {'angles': 'abc'},
])
def test_plan_refuses_bad_values(kwargs):
    with pytest.raises(ValueError):
        ScanPlan(**kwargs)


@pytest.mark.parametrize('code', [np.zeros((3, 4)), np.zeros(11), [[2] * 3] * 4, ['a'] * 12])
def test_plan_refuses_bad_codes(code):
    with pytest.raises(ValueError):
        ScanPlan().validate_code(code)


def test_range_table_hard_edges():
    m = RangeTableModel()
    # straight ahead at 1.5 m: in all three beams (edges included) from 6 dB up
    p = m.p_found(np.array(1.5), np.array(0.0))
    np.testing.assert_array_equal(p, [[0, 0, 0], [1, 1, 1], [1, 1, 1], [1, 1, 1]])
    # 70 deg to the left at 3.5 m: only the left beam, only at 12 dB
    x, y = 3.5 * math.cos(1.22), 3.5 * math.sin(1.22)
    p = m.p_found(np.array(x), np.array(y))
    assert p.sum() == 1.0 and p[3, 2] == 1.0
    # behind, or beyond the last range: nothing
    assert m.p_found(np.array(-0.5), np.array(0.0)).sum() == 0.0
    assert m.p_found(np.array(4.2), np.array(0.0)).sum() == 0.0
    assert m.max_range == 4.0


def test_range_table_noise_and_soft_edges():
    m = RangeTableModel(p_miss=0.1, p_false=0.02, edge_width=0.05)
    p = m.p_found(np.array([0.5, 20.0]), np.array([0.0, 0.0]))
    assert np.allclose(p[0, :, 1], 0.9, atol=1e-3)
    assert np.allclose(p[1], 0.02)
    edge = m.p_found(np.array(1.0), np.array(0.0))[0, 1]
    assert edge == pytest.approx(0.02 + 0.88 * 0.5)
    assert m.max_range > 4.0


@pytest.mark.parametrize('model', [RangeTableModel(edge_width=0.1, p_false=0.01),
                                   LinkBudgetModel(p_miss=0.02)])
def test_monotone_in_power_and_range(model):
    rng = np.random.default_rng(1)
    x = rng.uniform(-5, 5, 500)
    y = rng.uniform(-5, 5, 500)
    p = model.p_found(x, y)
    assert np.all(np.diff(p, axis=-2) >= -1e-12)
    # farther along the same ray never more likely
    p_far = model.p_found(1.3 * x, 1.3 * y)
    assert np.all(p_far <= p + 1e-12)


@pytest.mark.parametrize('model', [RangeTableModel(edge_width=0.05), LinkBudgetModel()])
def test_beams_are_mirror_symmetric(model):
    rng = np.random.default_rng(2)
    x = rng.uniform(-4, 4, 300)
    y = rng.uniform(-4, 4, 300)
    p = model.p_found(x, y)
    mirrored = model.p_found(x, -y)
    np.testing.assert_allclose(p, mirrored[..., ::-1], atol=1e-12)


def test_link_budget_table_1_straight_ahead():
    m = LinkBudgetModel()
    for r in (0.8, 0.93, 1.08):
        np.testing.assert_array_equal(m.expected_code(np.array(r), np.array(0.0)), TABLE_1)
    for r in (0.7, 1.2):
        assert not np.array_equal(m.expected_code(np.array(r), np.array(0.0)), TABLE_1)


def test_link_budget_back_lobe_answers_close_at_high_power():
    m = LinkBudgetModel()
    p = m.p_found(np.array(-0.2), np.array(0.0))
    assert p[-1, 1] > 0.5 and p[0, 1] < 0.5
    assert m.p_found(np.array(-1.0), np.array(0.0)).max() < 0.01
    assert m.gain_dbi(m.beamwidth / 2) == pytest.approx(m.antenna_gain_dbi - 3.0)
    assert m.max_range > m.read_range(12.0)


@pytest.mark.parametrize('model', [RangeTableModel(p_miss=0.1, p_false=0.05), LinkBudgetModel()])
def test_seeded_sampling_repeats_and_matches_probabilities(model):
    x = np.full(4000, 1.2)
    y = np.full(4000, 0.3)
    a = model.sample(x, y, np.random.default_rng(7))
    b = model.sample(x, y, np.random.default_rng(7))
    c = model.sample(x, y, np.random.default_rng(8))
    assert a.shape == (4000, 4, 3) and a.dtype == bool
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    p = model.p_found(np.array(1.2), np.array(0.3))
    np.testing.assert_allclose(a.mean(axis=0), p, atol=0.04)


def test_log_likelihood_matches_probabilities():
    m = LinkBudgetModel(p_miss=0.05, p_false=0.01)
    x, y = np.array([0.6, 2.0]), np.array([0.1, -1.0])
    code = np.zeros((4, 3), dtype=bool)
    code[2:, 1] = True
    p = m.p_found(x, y)
    expected = np.log(np.where(code, p, 1.0 - p)).sum(axis=(1, 2))
    np.testing.assert_allclose(m.log_likelihood(code, x, y), expected)
    flat = m.log_likelihood(m.plan.flatten(code), x, y)
    np.testing.assert_allclose(flat, expected)
    # a hard model gives a finite, very low likelihood to an impossible code
    hard = RangeTableModel()
    ll = hard.log_likelihood(np.ones((4, 3)), np.array(-3.0), np.array(0.0))
    assert np.isfinite(ll) and ll < -200


@pytest.mark.parametrize('params', [
    {'model': 'sonar'},
    {'ranges': [1.0, 2.0]},
    {'ranges': [1.0, -2.0, 3.0, 4.0]},
    {'ranges': [2.0, 1.0, 3.0, 4.0]},
    {'beam_half_width': 0.0},
    {'beam_half_width': float('inf')},
    {'p_miss': 0.7},
    {'p_false': -0.1},
    {'edge_width': -1.0},
    {'rnages': [1, 2, 3, 4]},
    {'model': 'link_budget', 'softness_db': 0.0},
    {'model': 'link_budget', 'beamwidth': -1.0},
    {'model': 'link_budget', 'front_to_back_db': -3.0},
    {'model': 'link_budget', 'frequency_hz': 0.0},
    {'model': 'link_budget', 'offset_dbm': 'loud'},
    {'model': 'link_budget', 'offset_dbm': True},
    {'model': 'link_budget', 'ranges': [1, 2, 3, 4]},
])
def test_bad_params_refused(params):
    with pytest.raises(ValueError):
        model_from_params(params)


def test_model_from_params_round_trip():
    for model in (RangeTableModel(ranges=(0.5, 1.0, 1.5, 2.5), p_miss=0.1, edge_width=0.02),
                  LinkBudgetModel(offset_dbm=2.0, beamwidth=1.0)):
        rebuilt = model_from_params(model.to_params())
        assert type(rebuilt) is type(model)
        assert rebuilt.to_params() == model.to_params()
    plan_model = model_from_params({'intensities_db': [0, 10], 'angles': [0.0],
                                    'ranges': [1, 2]})
    assert plan_model.plan.shape == (2, 1)


def test_bad_positions_refused():
    m = RangeTableModel()
    with pytest.raises(ValueError):
        m.p_found(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError):
        m.p_found(np.array([np.nan]), np.array([0.0]))
    with pytest.raises(ValueError):
        m.sample(np.zeros(2), np.zeros(2), rng=3)
