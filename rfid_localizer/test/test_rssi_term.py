"""The RSSI term moves the belief the right way: toward where the RSSI says, and under a
range scale s as a reader whose ranges are s times the model's would report it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.equivalent_models import rssi_model_for
from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import RangeTableModel
from rfid_localizer.estimators import make_estimator
from rfid_localizer.fusion import FusionConfig, RssiTerm

MODEL = RangeTableModel()
RSSI = rssi_model_for(MODEL)
BEARING = 0.1


def _at(r: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array(r * math.cos(BEARING)), np.array(r * math.sin(BEARING))


def _rssi_at(r: float) -> np.ndarray:
    return np.rint(RSSI.predicted_dbm(*_at(r)))


@pytest.mark.parametrize('method', ['fused', 'adaptive'])
def test_the_estimate_moves_toward_the_range_the_rssi_says(method):
    # One scan of a tag in the ring 2..3 m (the code says no more); its RSSI says 2.1 m or
    # 2.9 m. Ignoring the term gives both the same estimate; a wrong sign swaps them.
    code = MODEL.expected_code(*_at(2.5))
    est = {}
    for name, r in (('near', 2.1), ('far', 2.9), ('none', None)):
        e = make_estimator(method, MODEL, use_rssi=True, rssi_fading_db=0.0)
        rssi = None if r is None else np.where(code, _rssi_at(r), np.nan)
        est[name] = e.update(code, Pose2D(), rssi)
    near, far, none = est['near'], est['far'], est['none']
    assert near.found and far.found and none.found
    assert near.range < none.range - 0.1 < far.range - 0.2
    assert abs(near.range - 2.1) < abs(none.range - 2.1)
    assert abs(far.range - 2.9) < abs(none.range - 2.9)


@pytest.mark.parametrize('s_true', [0.8, 1.3])
def test_under_a_range_scale_the_term_is_the_scaled_readers(s_true):
    # RSSI of a reader whose ranges are s_true times the model's, seen at (x, y): the model's
    # at (x / s_true, y / s_true), i.e. 40 log10 s_true dB stronger. At (x, y) the term peaks
    # at s_true (a flipped shift would peak at 1 / s_true, a flipped term would bottom there).
    x, y = _at(2.0)
    code = MODEL.expected_code(x / s_true, y / s_true)
    rssi = np.where(code, RSSI.predicted_dbm(x / s_true, y / s_true), np.nan)
    scales = FusionConfig(learn_scale=True, n_scales=41).scales()
    term = RssiTerm(MODEL, sigma_db=2.0)
    ll = term.log_likelihood(code, rssi, np.atleast_1d(x), np.atleast_1d(y), scales)[:, 0]
    best = scales[int(np.argmax(ll))]
    assert best == pytest.approx(s_true, rel=0.03)
    assert np.all(np.diff(ll[scales <= best]) > 0) and np.all(np.diff(ll[scales >= best]) < 0)


def test_the_term_is_absent_without_rssi():
    code = MODEL.expected_code(*_at(2.5))
    term = RssiTerm(MODEL, sigma_db=2.0)
    lx, ly = np.array([1.0, 2.0]), np.array([0.0, 0.5])
    assert term.log_likelihood(code, np.full(code.shape, np.nan), lx, ly, np.ones(1)) is None
    # RSSI on reads that did not find the tag is not evidence either
    assert term.log_likelihood(code, np.where(code, np.nan, -50.0), lx, ly, np.ones(1)) is None


def _ring_cells() -> tuple[np.ndarray, np.ndarray]:
    r = np.linspace(1.2, 3.5, 24)
    return r * math.cos(BEARING), r * math.sin(BEARING)


def test_a_known_module_offset_is_taken_off_the_reports():
    code = MODEL.expected_code(*_at(2.0))
    rssi = np.where(code, _rssi_at(2.0), np.nan)
    lx, ly = _ring_cells()
    plain = RssiTerm(MODEL, sigma_db=3.0).log_likelihood(code, rssi, lx, ly, np.ones(1))
    shifted = RssiTerm(MODEL, sigma_db=3.0, offset_db=6.0).log_likelihood(
        code, rssi + 6.0, lx, ly, np.ones(1))
    assert np.allclose(plain, shifted)
    # and told nothing, the shifted reports pull the range in (a stronger tag is nearer)
    naive = RssiTerm(MODEL, sigma_db=3.0).log_likelihood(code, rssi + 6.0, lx, ly, np.ones(1))
    assert np.argmax(naive[0]) < np.argmax(plain[0])


def test_an_unknown_offset_is_integrated_out_per_scan():
    # With the offset's stddev far above the noise, a common shift of every report changes
    # the term by nearly the same amount in every cell (only the scan's differences count);
    # with none, it moves the belief. The marginal never exceeds the exact term's range of
    # values: it is the same quadratic with the common part discounted.
    code = MODEL.expected_code(*_at(2.0))
    rssi = np.where(code, _rssi_at(2.0), np.nan)
    lx, ly = _ring_cells()
    for tau, spread in ((0.0, 1.0), (50.0, 0.05)):
        term = RssiTerm(MODEL, sigma_db=3.0, offset_sigma_db=tau)
        a = term.log_likelihood(code, rssi, lx, ly, np.ones(1))[0]
        b = term.log_likelihood(code, rssi + 6.0, lx, ly, np.ones(1))[0]
        change = b - a
        if tau:
            assert np.ptp(change) < spread
        else:
            assert np.ptp(change) > spread
    exact = RssiTerm(MODEL, sigma_db=3.0).log_likelihood(code, rssi, lx, ly, np.ones(1))
    loose = RssiTerm(MODEL, sigma_db=3.0, offset_sigma_db=3.0).log_likelihood(
        code, rssi, lx, ly, np.ones(1))
    assert np.all(loose >= exact - 1e-9)
    for bad in ({'rssi_offset_db': math.nan}, {'rssi_offset_sigma_db': -1.0},
                {'rssi_offset_db': 80.0}):
        with pytest.raises(ValueError):
            FusionConfig(**bad)


def test_the_factorised_term_is_the_sum_over_reads():
    # The term as a sum over the reads found of the squared residual against the model's
    # prediction at each cell, for codes and reports drawn at random.
    rng = np.random.default_rng(4)
    lx, ly = rng.uniform(-4.0, 4.0, (2, 7, 5))
    scales = FusionConfig(learn_scale=True).scales()
    term = RssiTerm(MODEL, sigma_db=3.0, offset_db=1.5)
    for _ in range(20):
        code = rng.random(MODEL.plan.shape) < 0.6
        rssi = np.where(rng.random(MODEL.plan.shape) < 0.9, rng.normal(-60, 8, code.shape),
                        np.nan)
        valid = np.isfinite(rssi) & code
        if not valid.any():
            continue
        r = np.maximum(np.hypot(lx, ly), 1e-3)[..., None, None]
        pred = RSSI.predicted_rb(r, MODEL._off_boresight(np.arctan2(ly, lx))) + 1.5
        t = (40.0 * np.log10(scales))[:, None, None, None, None]
        e = np.where(valid, np.where(valid, rssi, 0.0) - pred - t, 0.0)
        expected = -(e * e).sum(axis=(-2, -1)) / (2.0 * 9.0)
        np.testing.assert_allclose(term.log_likelihood(code, rssi, lx, ly, scales), expected,
                                   rtol=1e-5, atol=1e-3)


def _learning_term(tau: float = 6.0, mean: float = 0.0) -> RssiTerm:
    return RssiTerm(MODEL, sigma_db=3.0, offset_db=mean, offset_sigma_db=tau,
                    learn_offset=True)


def test_one_cell_learns_the_conjugate_posterior():
    # All belief on one cell, scale 1: the offset's posterior is the Gaussian one of m
    # reports, each the prediction plus the offset plus noise.
    code = MODEL.expected_code(*_at(2.0))
    pred = RSSI.predicted_dbm(*_at(2.0))
    rssi = np.where(code, np.rint(pred) - 5.0, np.nan)
    lx, ly = (np.atleast_1d(v) for v in _at(2.0))
    term = _learning_term(tau=6.0, mean=1.0)
    term.log_likelihood(code, rssi, lx, ly, np.ones(1))
    assert term.learn(np.ones((1, 1)))
    valid = np.isfinite(rssi) & code
    m = int(valid.sum())
    precision = 1.0 / 36.0 + m / 9.0
    mean = (1.0 / 36.0 + float((rssi - pred)[valid].sum()) / 9.0) / precision
    assert term.offset_db == pytest.approx(mean, abs=1e-6)
    assert term.offset_sigma_db == pytest.approx(math.sqrt(1.0 / precision), rel=1e-6)
    # once: a second call without a new scan learns nothing
    assert not term.learn(np.ones((1, 1)))
    assert term.offset_db == pytest.approx(mean, abs=1e-6)
    # a posterior that is not a distribution teaches nothing either
    term.log_likelihood(code, rssi, lx, ly, np.ones(1))
    assert not term.learn(np.full((1, 1), np.nan))
    assert term.offset_db == pytest.approx(mean, abs=1e-6)


def test_a_scale_and_an_offset_are_one_shift_of_the_reports():
    # Belief on one cell at scale s: the reports read 40 log10 s dB stronger are explained by
    # the scale, not by the offset.
    s = 1.25
    code = MODEL.expected_code(*_at(2.0))
    rssi = np.where(code, RSSI.predicted_dbm(*_at(2.0)) + 40.0 * math.log10(s), np.nan)
    lx, ly = (np.atleast_1d(v) for v in _at(2.0))
    term = _learning_term()
    scales = np.array([1.0, s])
    term.log_likelihood(code, rssi, lx, ly, scales)
    term.learn(np.array([[0.0], [1.0]]))
    assert term.offset_db == pytest.approx(0.0, abs=1e-6)


def test_a_split_belief_learns_the_mixtures_mean_and_spread():
    # Half the belief 1.6 m away, half 2.6 m: the offset's mean is the two cells' average
    # and its stddev covers their disagreement (8 dB of range between them).
    code = MODEL.expected_code(*_at(2.0))
    rssi = np.where(code, _rssi_at(2.0), np.nan)
    near, far = _at(1.6), _at(2.6)
    lx, ly = np.array([near[0], far[0]]), np.array([near[1], far[1]])
    means = []
    for cell in (0, 1):
        one = _learning_term()
        one.log_likelihood(code, rssi, lx[cell:cell + 1], ly[cell:cell + 1], np.ones(1))
        one.learn(np.ones((1, 1)))
        means.append(one.offset_db)
        conditional = one.offset_sigma_db
    both = _learning_term()
    both.log_likelihood(code, rssi, lx, ly, np.ones(1))
    both.learn(np.array([[0.5, 0.5]]))
    assert means[0] < -3.0 < 3.0 < means[1]
    assert both.offset_db == pytest.approx(sum(means) / 2.0, abs=1e-6)
    assert both.offset_sigma_db == pytest.approx(
        math.hypot(conditional, (means[1] - means[0]) / 2.0), rel=1e-6)


@pytest.mark.parametrize('method', ['fused', 'adaptive'])
@pytest.mark.parametrize('offset', [-6.0, 6.0])
def test_an_approach_learns_the_modules_offset(method, offset):
    # A module `offset` dB off the model, read along a straight approach: the localizer
    # that learns the offset ends near it, and keeps it for the next tag (reset).
    est = make_estimator(method, MODEL, use_rssi=True, rssi_offset_sigma_db=8.0,
                         learn_rssi_offset=True)
    rng = np.random.default_rng(2)
    tag = (3.2, 0.4)
    for k in range(9):
        pose = Pose2D(0.3 * k, 0.0, 0.0)
        x, y = pose.to_local(*tag)
        code = MODEL.expected_code(x, y)
        rssi = np.where(code, np.rint(RSSI.predicted_dbm(x, y) + offset
                                      + rng.normal(0.0, 2.0, code.shape)), np.nan)
        e = est.update(code, pose, rssi)
    mean, sd = est.belief.rssi_offset()
    assert abs(mean - offset) < max(2.0, 2.0 * sd) and sd < 3.0
    assert math.hypot(e.x - x, e.y - y) < 0.2  # the estimate is in the robot's frame
    est.reset()
    assert est.belief.rssi_offset() == (mean, sd)
    assert make_estimator(method, MODEL, use_rssi=True, rssi_offset_sigma_db=8.0,
                          learn_rssi_offset=True).belief.rssi_offset() == (0.0, 8.0)


def test_learning_needs_an_offset_stddev():
    with pytest.raises(ValueError, match='learn_rssi_offset needs'):
        FusionConfig(learn_rssi_offset=True)
    with pytest.raises(ValueError, match='must be a bool'):
        FusionConfig(learn_rssi_offset=1, rssi_offset_sigma_db=3.0)
    assert FusionConfig(learn_rssi_offset=True, rssi_offset_sigma_db=3.0).learn_rssi_offset
