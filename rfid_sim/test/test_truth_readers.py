from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from rfid_core.equivalent_models import (
    boresight_read_ranges,
    link_budget_like,
    nominal_read_ranges,
    range_table_like,
    rssi_model_for,
    with_edges,
)
from rfid_core.rssi import log_bin_probability, RSSI_MAX_DBM, RSSI_MIN_DBM, RssiModel
from rfid_core.sensor_model import LinkBudgetModel, RangeTableModel
from rfid_sim.truth_readers import (
    Fixed,
    half_wave_dipole_scale,
    PerTagScale,
    Realistic,
    sample_with_rssi,
    truth_from_params,
    TruthReader,
)


def _crossing(model, angle_index: int, level_index: int) -> float:
    """Where P(found) along antenna j's boresight first falls through 0.5 (dense grid)."""
    a = model.plan.angles[angle_index]
    r = np.linspace(0.05, 8.0, 40_001)  # 0.2 mm steps
    p = model.p_found(r * math.cos(a), r * math.sin(a))[:, level_index, angle_index]
    k = int(np.argmax(p < 0.5))
    assert k > 0 and p[k - 1] >= 0.5
    return float(r[k])


@pytest.mark.parametrize('base', [RangeTableModel(), RangeTableModel(edge_width=0.2),
                                  LinkBudgetModel()])
@pytest.mark.parametrize('scale', [0.8, 1.25])
def test_scaled_truth_crosses_one_half_at_scale_times_the_belief(base, scale):
    truth = TruthReader(base, range_scale=scale)
    for i in range(4):
        for j in range(3):
            assert _crossing(truth, j, i) == pytest.approx(scale * _crossing(base, j, i),
                                                           abs=5e-4)


def test_per_angle_and_per_level_scales_move_only_their_reads():
    base = LinkBudgetModel()
    truth = TruthReader(base, angle_scale=(0.8, 1.0, 1.2), level_scale=(1.0, 1.0, 1.0, 0.9))
    ranges = boresight_read_ranges(base)
    want = ranges * np.array([0.8, 1.0, 1.2])[None, :] * np.array([1, 1, 1, 0.9])[:, None]
    np.testing.assert_allclose(boresight_read_ranges(truth), want, rtol=1e-6)
    assert _crossing(truth, 2, 1) == pytest.approx(1.2 * _crossing(base, 2, 1), abs=5e-4)


@pytest.mark.parametrize('base', [RangeTableModel(p_miss=0.05, p_false=0.02),
                                  LinkBudgetModel(p_miss=0.1)])
def test_identity_truth_is_the_base_exactly(base):
    truth = TruthReader(base)
    rng = np.random.default_rng(4)
    x, y = rng.uniform(-5, 5, 500), rng.uniform(-5, 5, 500)
    np.testing.assert_array_equal(truth.p_found(x, y), base.p_found(x, y))
    np.testing.assert_array_equal(truth.sample(x, y, np.random.default_rng(9)),
                                  base.sample(x, y, np.random.default_rng(9)))
    assert truth.max_range == base.max_range


def test_beam_scale_narrows_the_beams_around_each_antenna():
    base = RangeTableModel()  # 45 deg half-width, hard edges
    narrow = TruthReader(base, beam_scale=0.5)
    off = math.radians(30.0)
    for j, a in enumerate(base.plan.angles):
        x, y = 0.5 * math.cos(a + off), 0.5 * math.sin(a + off)
        assert base.p_found(x, y)[3, j] == 1.0 and narrow.p_found(x, y)[3, j] == 0.0
        x, y = 0.5 * math.cos(a - math.radians(20.0)), 0.5 * math.sin(a - math.radians(20.0))
        assert narrow.p_found(x, y)[3, j] == 1.0
    # a wider link-budget beam: the truth at 2 phi is the base at phi
    lb = LinkBudgetModel()
    wide = TruthReader(lb, beam_scale=2.0)
    phi = 0.3
    far_off = wide.p_found(2.0 * math.cos(2 * phi), 2.0 * math.sin(2 * phi))[:, 1]
    np.testing.assert_allclose(far_off, lb.p_found(2.0 * math.cos(phi), 2.0 * math.sin(phi))[:, 1])


def test_edges_override_and_misses():
    soft = with_edges(RangeTableModel(), edge_width=0.2)
    assert soft.p_found(2.0, 0.0)[1, 1] == pytest.approx(0.5)
    assert 0.0 < soft.p_found(2.2, 0.0)[1, 1] < 0.5
    hard = with_edges(LinkBudgetModel(), softness_db=0.05)
    r = LinkBudgetModel().read_range(6.0)
    assert hard.p_found(0.97 * r, 0.0)[1, 1] > 0.99 and hard.p_found(1.03 * r, 0.0)[1, 1] < 0.01
    with pytest.raises(ValueError):
        with_edges(RangeTableModel(), softness_db=1.0)
    noisy = TruthReader(RangeTableModel(), p_miss=0.1, p_false=0.03)
    p = noisy.p_found(np.array([0.5, 10.0]), np.array([0.0, 0.0]))
    assert p[0, 3, 1] == pytest.approx(0.9) and p[1, 3, 1] == pytest.approx(0.03)


def test_nested_truth_readers_merge():
    inner = TruthReader(RangeTableModel(), range_scale=1.1, fading_sigma_db=2.0, p_miss=0.1)
    outer = TruthReader(inner, range_scale=2.0)
    assert isinstance(outer.base, RangeTableModel)
    np.testing.assert_allclose(outer.scales, 2.2)
    assert outer.fading_sigma_db == 2.0 and outer.p_miss == 0.1
    rebuilt = truth_from_params(outer.to_params())
    np.testing.assert_array_equal(rebuilt.p_found(1.0, 2.0), outer.p_found(1.0, 2.0))


@pytest.mark.parametrize('kwargs', [{'range_scale': 0.0}, {'range_scale': math.nan},
                                    {'angle_scale': (1.0, 1.0)}, {'beam_scale': -1.0},
                                    {'fading_sigma_db': -1.0}, {'fading_per': 'tag'},
                                    {'p_miss': 0.6}, {'level_scale': 'abcd'}])
def test_truth_refuses_bad_settings(kwargs):
    with pytest.raises(ValueError):
        TruthReader(RangeTableModel(), **kwargs)


def test_fading_keeps_p_found_and_spreads_the_hard_edge_as_the_margin_predicts():
    sigma = 2.0
    truth = TruthReader(RangeTableModel(), fading_sigma_db=sigma)
    np.testing.assert_array_equal(truth.p_found(2.1, 0.0), RangeTableModel().p_found(2.1, 0.0))
    n = 20_000
    codes = truth.sample(np.full(n, 2.1), np.zeros(n), np.random.default_rng(12))
    freq = codes[:, :, 1].mean(axis=0)
    # found at level i iff R_i 10^(X/20) >= 2.1 m: P = P(X >= 20 log10(2.1 / R_i))
    for i, r_i in enumerate((1.0, 2.0, 3.0, 4.0)):
        z = 20.0 * math.log10(2.1 / r_i) / sigma
        want = 0.5 * math.erfc(z / math.sqrt(2.0)) if abs(z) < 4.0 else float(z < 0)
        bound = 4.0 * math.sqrt(max(want * (1.0 - want), 1e-4) / n)
        assert abs(freq[i] - want) < bound, (i, freq[i], want)
    # level 1 sits on the edge: without the fade it would never be found
    assert 0.3 < freq[1] < 0.5
    np.testing.assert_allclose(truth.p_found_faded(2.1, 0.0)[:, 1], freq, atol=0.02)


def test_fading_per_angle_draws_one_margin_for_all_levels():
    truth = TruthReader(RangeTableModel(), fading_sigma_db=3.0, fading_per='angle')
    codes = truth.sample(np.full(5000, 2.5), np.zeros(5000), np.random.default_rng(3))
    col = codes[:, :, 1]
    # one margin per angle: a code never skips a level (found at i implies found above i)
    assert np.all(col[:, 1:] >= col[:, :-1])
    per_read = TruthReader(RangeTableModel(), fading_sigma_db=3.0)
    col = per_read.sample(np.full(5000, 2.5), np.zeros(5000), np.random.default_rng(3))[:, :, 1]
    assert np.any(col[:, 1:] < col[:, :-1])


def test_factories_are_deterministic_per_seed_and_vary_across_seeds():
    belief = RangeTableModel()
    factories = [PerTagScale(belief, 'lognormal'), PerTagScale(belief, 'uniform'),
                 PerTagScale(belief, 'dipole'), Realistic(belief)]
    x, y = np.array([1.5, 2.5, 3.5]), np.array([0.2, -0.4, 0.1])
    for f in factories:
        a = f(np.random.default_rng(7)).p_found(x, y)
        b = f(np.random.default_rng(7)).p_found(x, y)
        np.testing.assert_array_equal(a, b)
        draws = [nominal_read_ranges(f(np.random.default_rng(s)))[3, 1] for s in range(20)]
        assert np.std(draws) > 0.02
        # a pool worker gets a pickled copy: it must draw the same truths
        c = pickle.loads(pickle.dumps(f))(np.random.default_rng(7)).p_found(x, y)
        np.testing.assert_array_equal(a, c)
    assert Fixed(belief)(np.random.default_rng(1)) is belief


def test_per_tag_scale_distributions():
    rng = np.random.default_rng(5)
    logn = PerTagScale(RangeTableModel(), 'lognormal', sigma_db=2.0)
    s = np.array([logn.draw_scale(rng) for _ in range(4000)])
    assert np.std(20.0 * np.log10(s)) == pytest.approx(2.0, rel=0.06)
    uni = PerTagScale(RangeTableModel(), 'uniform', low=0.7, high=1.3)
    s = np.array([uni.draw_scale(rng) for _ in range(4000)])
    assert s.min() >= 0.7 and s.max() <= 1.3 and np.mean(s) == pytest.approx(1.0, abs=0.02)
    dip = PerTagScale(RangeTableModel(), 'dipole', max_tilt=math.radians(45.0))
    s = np.array([dip.draw_scale(rng) for _ in range(4000)])
    assert np.median(s) == pytest.approx(1.0, abs=0.02)
    assert s.max() <= 1.0 / float(half_wave_dipole_scale(math.radians(22.5))) + 1e-12
    assert half_wave_dipole_scale(0.0) == pytest.approx(1.0)
    assert half_wave_dipole_scale(math.radians(45.0)) == pytest.approx(0.628, abs=1e-3)


def test_realistic_reaches_shorter_and_further_than_the_belief():
    belief = RangeTableModel()
    f = Realistic(belief)
    ratio = np.array([nominal_read_ranges(f(np.random.default_rng(s))) / belief.ranges[3]
                      for s in range(200)])[:, 3, 1]
    assert ratio.min() < 0.85 and ratio.max() > 1.15
    assert np.median(ratio) == pytest.approx(1.0, abs=0.1)
    assert isinstance(f.base, TruthReader) and isinstance(f.base.base, LinkBudgetModel)


def test_other_kind_of_reader_has_the_same_boresight_read_ranges():
    table = RangeTableModel(ranges=(0.8, 1.7, 2.5, 3.6), p_miss=0.05)
    lb = link_budget_like(table)
    np.testing.assert_allclose(boresight_read_ranges(lb)[:, 1], table.ranges, rtol=0.01)
    assert lb.p_miss == 0.05
    link = LinkBudgetModel()
    assert isinstance(link_budget_like(range_table_like(link)), LinkBudgetModel)
    rt = range_table_like(link)
    want = [link.read_range(i) for i in link.plan.intensities_db]
    np.testing.assert_allclose(rt.ranges, want, rtol=0.01)
    np.testing.assert_allclose(boresight_read_ranges(rt)[:, 0], want, rtol=0.01)
    np.testing.assert_allclose(nominal_read_ranges(TruthReader(rt, range_scale=1.5)),
                               1.5 * boresight_read_ranges(rt), rtol=0.01)
    assert rt.beam_half_width == pytest.approx(link.beamwidth / 2.0)


# -- RSSI --------------------------------------------------------------------------------------


def test_rssi_falls_40_db_per_decade_is_quantised_and_clipped():
    rm = RssiModel(LinkBudgetModel(), noise_db=3.0)
    rng = np.random.default_rng(2)
    n = 4000
    near = rm.observe(rm.predicted_dbm(np.full(n, 0.3), np.zeros(n)), True, rng)
    far = rm.observe(rm.predicted_dbm(np.full(n, 3.0), np.zeros(n)), True, rng)
    assert np.mean(near - far) == pytest.approx(40.0, abs=0.4)
    assert np.all(near == np.rint(near))
    assert np.std(near[:, 3, 1]) == pytest.approx(math.sqrt(9.0 + 1.0 / 12.0), rel=0.07)
    pred = np.array([[200.0, -500.0, -60.2]])
    out = rm.observe(pred, [[True, True, False]], rng)
    assert out[0, 0] == RSSI_MAX_DBM and out[0, 1] == RSSI_MIN_DBM and math.isnan(out[0, 2])


def test_rssi_likelihood_integrates_the_bin_and_ignores_nan():
    total = np.exp(log_bin_probability(np.arange(-200, 200) - 0.5, np.arange(-200, 200) + 0.5))
    assert total.sum() == pytest.approx(1.0, abs=1e-6)
    assert np.isfinite(log_bin_probability(50.0, 51.0))
    rm = RssiModel(LinkBudgetModel(), noise_db=2.0)
    mu = np.full((4, 3), -60.3)
    obs = np.full((4, 3), np.nan)
    assert rm.log_likelihood_of(obs, mu) == 0.0
    obs[0, 0] = -60.0
    p = 0.5 * (math.erf(0.8 / (2.0 * math.sqrt(2))) - math.erf(-0.2 / (2.0 * math.sqrt(2))))
    assert rm.log_likelihood_of(obs, mu) == pytest.approx(math.log(p), rel=1e-6)
    obs[1, 1] = np.inf  # garbage contributes nothing either
    assert rm.log_likelihood_of(obs, mu) == pytest.approx(math.log(p), rel=1e-6)
    obs[0, 0] = RSSI_MAX_DBM  # the clipped bin reaches to infinity
    assert rm.log_likelihood_of(obs, np.full((4, 3), 500.0)) == pytest.approx(0.0, abs=1e-9)


def test_rssi_likelihood_peaks_at_the_true_position():
    belief = RangeTableModel()
    rm = rssi_model_for(belief)
    truth = TruthReader(belief)
    tx, ty = 1.6, 0.4
    code, rssi = sample_with_rssi(truth, np.array(tx), np.array(ty), np.random.default_rng(8))
    assert np.array_equal(np.isfinite(rssi), code)
    # the noise-free report of the truth peaks the likelihood at the truth
    exact = np.where(code, np.rint(rm.predicted_dbm(tx, ty)), np.nan)
    rs = np.linspace(0.5, 3.0, 251)
    ll = rm.log_likelihood(exact, rs * math.cos(math.atan2(ty, tx)),
                           rs * math.sin(math.atan2(ty, tx)))
    assert rs[int(np.argmax(ll))] == pytest.approx(math.hypot(tx, ty), abs=0.03)
    # noisy reports: the average log-likelihood still peaks at the truth's range
    rng = np.random.default_rng(11)
    acc = np.zeros_like(rs)
    for _ in range(50):
        _, noisy = truth.sample_with_rssi(np.array(tx), np.array(ty), rng)
        acc += rm.log_likelihood(noisy, rs * math.cos(math.atan2(ty, tx)),
                                 rs * math.sin(math.atan2(ty, tx)))
    assert rs[int(np.argmax(acc))] == pytest.approx(math.hypot(tx, ty), abs=0.05)


def test_truth_rssi_follows_the_effective_range():
    base = LinkBudgetModel()
    truth = TruthReader(base, range_scale=2.0)
    n = 3000
    _, r_truth = truth.sample_with_rssi(np.full(n, 1.0), np.zeros(n), np.random.default_rng(1))
    _, r_base = sample_with_rssi(base, np.full(n, 0.5), np.zeros(n), np.random.default_rng(1))
    # the truth at 1 m is the base at 0.5 m: the same reports
    np.testing.assert_allclose(np.nanmean(r_truth[:, 3, 1]), np.nanmean(r_base[:, 3, 1]),
                               atol=0.3)
