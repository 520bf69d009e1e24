"""The RSSI term's robust parts against closed forms: the Gaussian normaliser of residuals
that share an offset, the two-part mixture of a scan's term, and the ceiling that leaves
saturated reports out."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from rfid_core.equivalent_models import rssi_model_for
from rfid_core.sensor_model import link_budget_for_levels
from rfid_localizer.fusion import (
    FusionConfig,
    gaussian_log_norm,
    robust_scan_term,
    RSSI_OUTLIER_SPAN_DB,
    RssiTerm,
)


@pytest.mark.parametrize('m, var, tau2', [(1, 4.0, 0.0), (5, 20.0, 36.0), (12, 2.5, 1.0)])
def test_the_normaliser_is_the_correlated_gaussians(m, var, tau2):
    # log N(0; 0, var I + tau2 1 1^T) from scipy: the quadratic is 0 there
    cov = var * np.eye(m) + tau2 * np.ones((m, m))
    want = multivariate_normal(np.zeros(m), cov).logpdf(np.zeros(m))
    assert gaussian_log_norm(m, var, tau2) == pytest.approx(want, rel=1e-12)


def test_the_mixture_is_the_closed_form_and_bounded_below():
    m, var, tau2, share = 6, 16.0, 4.0, 0.05
    quad = np.array([0.0, -5.0, -50.0, -5000.0], dtype=np.float32)
    got = robust_scan_term(quad, m, var, tau2, share).astype(float)
    norm = gaussian_log_norm(m, var, tau2)
    flat = share * RSSI_OUTLIER_SPAN_DB ** -m
    want = np.log((1 - share) * np.exp(quad.astype(float) + norm) + flat) - math.log(flat)
    assert got == pytest.approx(want, rel=1e-5, abs=1e-4)
    # a scan the model cannot explain costs nothing more than the outlier's own odds
    assert got[-1] == pytest.approx(0.0, abs=1e-4)
    # and the order of the cells is kept: a better fit never scores less
    assert np.all(np.diff(got) <= 0.0)


def _term(**kw) -> RssiTerm:
    model = link_budget_for_levels(8)
    return RssiTerm(model, 4.5, **kw)


def test_reports_at_the_ceiling_are_left_out():
    term = _term(ceiling_dbm=-32.0)
    plan = term.model.plan
    code = np.ones(plan.shape, dtype=bool)
    lx, ly = np.array([[0.3]]), np.array([[0.0]])
    scales = np.ones(1)
    rssi = np.full(plan.shape, -25.0)  # all saturated: nothing the term can use
    assert term.log_likelihood(code, rssi, lx, ly, scales) is None
    below = np.full(plan.shape, np.nan)
    below[0, 1] = -50.0
    with_sat = rssi.copy()
    with_sat[0, 1] = -50.0
    a = term.log_likelihood(code, below, lx, ly, scales)
    b = term.log_likelihood(code, with_sat, lx, ly, scales)
    assert a is not None and b is not None and np.array_equal(a, b)
    # without a ceiling the saturated reports count
    c = _term().log_likelihood(code, with_sat, lx, ly, scales)
    assert c is not None and not np.allclose(c, a)


def test_an_outlier_scan_cannot_wreck_the_true_cell():
    # A scan whose RSSI is 30 dB below the model's at the true cell: the Gaussian term
    # rules that cell out by hundreds of nats against a far one, the mixture by little.
    model = link_budget_for_levels(8)
    plan = model.plan
    code = np.zeros(plan.shape, dtype=bool)
    code[4:, 1] = True
    true = (np.array([[0.9]]), np.array([[0.0]]))
    far = (np.array([[3.5]]), np.array([[0.0]]))
    mean = rssi_model_for(model).predicted_dbm(np.array(0.9), np.array(0.0))
    rssi = np.where(code, np.rint(mean) - 30.0, np.nan)
    for share, bound in ((0.0, None), (0.05, 10.0)):
        term = RssiTerm(model, 4.5, outlier_share=share)
        lt = float(term.log_likelihood(code, rssi, *true, np.ones(1)).ravel()[0])
        lf = float(term.log_likelihood(code, rssi, *far, np.ones(1)).ravel()[0])
        if bound is None:
            assert lf - lt > 50.0
        else:
            assert lf - lt < bound


def test_config_refuses_bad_robust_settings():
    for kw in ({'rssi_ceiling_dbm': 200.0}, {'rssi_outlier_share': 0.5},
               {'rssi_outlier_share': -0.1}, {'rssi_ceiling_dbm': math.nan}):
        with pytest.raises(ValueError):
            FusionConfig(**kw)
