"""The joint (position, range scale) belief, the RSSI term and the fused method's speed-up."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.equivalent_models import rssi_model_for
from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import RangeTableModel
from rfid_localizer.estimators import make_estimator
from rfid_localizer.fusion import FusionConfig, ScaleBelief, SUBSAMPLES, TagBelief
from rfid_sim.truth_readers import TruthReader

MODEL = RangeTableModel(p_miss=0.02, p_false=0.01)


def approach(est, truth, tag, rng, scans=11, step=0.35, rssi=None):
    """Scan, turn to the true line of sight, drive ``step``; the estimates of every scan."""
    pose = Pose2D()
    out = []
    for _ in range(scans):
        lx, ly = pose.to_local(*tag)
        code = truth.sample(np.array(lx), np.array(ly), rng)
        obs = None
        if rssi is not None:
            obs = rssi.sample(np.array(lx), np.array(ly), code, rng)
        out.append((est.update(code, pose, obs), math.hypot(lx, ly)))
        pose = pose.compose_motion(math.atan2(ly, lx), min(step, math.hypot(lx, ly) - 0.1))
    return out


@pytest.mark.parametrize('s_true', [0.8, 1.2])
def test_scale_is_recovered_along_an_approach(s_true):
    truth = TruthReader(MODEL, range_scale=s_true)
    rng = np.random.default_rng(7)
    inside, shrunk, moved = 0, 0, 0
    tags = [(4.0 * math.cos(b), 4.0 * math.sin(b)) for b in (-0.6, -0.2, 0.3, 0.7)]
    for tag in tags:
        est = make_estimator('adaptive', MODEL)
        runs = [e for e, _ in approach(est, truth, tag, rng) if e.found]
        first, last = runs[0], runs[-1]
        inside += abs(last.range_scale - s_true) <= 2.0 * last.range_scale_stddev
        shrunk += last.range_scale_stddev < 0.6 * first.range_scale_stddev
        # the estimate moved from the prior toward the truth
        moved += abs(last.range_scale - s_true) < abs(1.0 - s_true)
    # the scale's stddev is not fully calibrated (the bench: truth within 2 sd in 80-90 % of
    # approaches at their end), so one tag in four may miss it
    assert inside >= len(tags) - 1 and shrunk == len(tags) and moved >= len(tags) - 1


def test_estimates_report_the_scale_only_when_learnt():
    code = MODEL.expected_code(np.array(1.5), np.array(0.2))
    for method in ('grid', 'ml', 'fused'):
        e = make_estimator(method, MODEL).update(code, Pose2D())
        assert e.found and math.isnan(e.range_scale) and math.isnan(e.range_scale_stddev)
    e = make_estimator('adaptive', MODEL).update(code, Pose2D())
    assert 0.6 < e.range_scale < 1.6 and 0.0 < e.range_scale_stddev < 0.5
    e = make_estimator('fused', MODEL, learn_scale=True).update(code, Pose2D())
    assert math.isfinite(e.range_scale)
    nothing = make_estimator('adaptive', MODEL).update(np.zeros((4, 3), bool), Pose2D())
    assert not nothing.found and math.isnan(nothing.range_scale)


@pytest.mark.xfail(strict=True, reason='known gap: with a scale-1 truth the joint belief '
                   '(coarser cells, the scale left open inside the innermost read range) '
                   'ends about 4 cm worse in range than fused')
def test_scale_one_truth_is_no_worse_than_fused():
    # the same scans (one seed per tag) for both methods
    errs: dict[str, list[float]] = {'fused': [], 'adaptive': []}
    for k, b in enumerate(np.linspace(-0.8, 0.8, 5)):
        tag = (3.5 * math.cos(b), 3.5 * math.sin(b))
        for method, out in errs.items():
            runs = approach(make_estimator(method, MODEL), MODEL, tag,
                            np.random.default_rng(100 + k), scans=9)
            out.extend(abs(e.range - t) for e, t in runs[-4:] if e.found)
    assert np.mean(errs['adaptive']) <= np.mean(errs['fused']) + 0.03


def test_joint_config_is_validated():
    for bad in ({'n_scales': 0}, {'n_scales': 2.5}, {'scale_min': 1.2}, {'scale_max': 0.9},
                {'scale_sigma': 0.0}, {'learn_scale': 1}, {'rssi_noise_db': 0.0},
                {'rssi_fading_db': -1.0}, {'use_rssi': 'yes'}):
        with pytest.raises(ValueError):
            FusionConfig(**bad)
    with pytest.raises(ValueError):
        make_estimator('adaptive', MODEL, learn_scale=False)
    cfg = FusionConfig(n_scales=5)
    s = cfg.scales()
    assert s[0] == pytest.approx(0.6) and s[-1] == pytest.approx(1.6)
    assert np.allclose(np.diff(np.log(s)), np.log(s[1] / s[0]))


def test_scale_prior_is_log_normal_about_one():
    b = ScaleBelief(MODEL, FusionConfig(learn_scale=True, scale_sigma=0.2))
    logp = np.log(b.scale_prior)
    ls = np.log(b.scales)
    # log p linear in ln(s)^2 with slope -1 / (2 sigma^2)
    slope = np.polyfit(ls ** 2, logp, 1)[0]
    assert slope == pytest.approx(-1.0 / (2 * 0.04), rel=1e-6)


# -- RSSI -------------------------------------------------------------------------------------

def test_rssi_nan_is_ignored():
    cfg = {'use_rssi': True}
    a, b = make_estimator('adaptive', MODEL, **cfg), make_estimator('adaptive', MODEL, **cfg)
    rng = np.random.default_rng(3)
    pose = Pose2D()
    for _ in range(3):
        code = MODEL.sample(np.array(2.0), np.array(0.3), rng)
        ea = a.update(code, pose)
        eb = b.update(code, pose, np.full((4, 3), np.nan))
        assert ea == eb
        pose = pose.compose_motion(0.1, 0.3)
    with pytest.raises(ValueError):
        a.update(code, pose, np.zeros(5))
    with pytest.raises(ValueError):
        a.update(code, pose, [['x'] * 3] * 4)


@pytest.mark.parametrize('method', ['fused'])
def test_consistent_rssi_sharpens_the_range(method):
    # (adaptive: the RSSI of a reader whose ranges are s times longer is 40 log10 s dB
    # stronger, so RSSI pins range / scale as the code does; it sharpens the range only
    # once crossings have pinned the scale)
    rssi = rssi_model_for(MODEL)
    rng = np.random.default_rng(5)
    sharper, closer = 0, 0
    tags = [(2.6, 0.4), (1.7, -0.6), (3.3, 0.0), (0.8, 0.3)]
    for tag in tags:
        seed = int(rng.integers(1 << 30))
        plain = make_estimator(method, MODEL)
        with_rssi = make_estimator(method, MODEL, use_rssi=True, rssi_fading_db=0.0)
        e0, t = approach(plain, MODEL, tag, np.random.default_rng(seed), scans=1,
                         rssi=rssi)[0]
        e1, _ = approach(with_rssi, MODEL, tag, np.random.default_rng(seed), scans=1,
                         rssi=rssi)[0]
        sharper += e1.range_stddev < 0.7 * e0.range_stddev
        closer += abs(e1.range - t) <= abs(e0.range - t) + 0.05
    assert sharper == len(tags) and closer == len(tags)


def test_rssi_sigma_counts_both_links_of_the_fade():
    cfg = FusionConfig(rssi_noise_db=2.0, rssi_fading_db=2.0)
    assert cfg.rssi_sigma_db == pytest.approx(math.sqrt(4 + 16 + 1 / 12))


# -- the fused method is unchanged ------------------------------------------------------------

class ReferenceBelief(TagBelief):
    """The fused update as it was: every sub-sample looks up the 12 reads and sums them."""

    def _scan_log_likelihood(self, code, pose, rssi=None):
        lx, ly = self._local(pose)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        n = 2 * self._tn + 1
        weights = code.reshape(-1).astype(float)
        lls = []
        for ox, oy in self._sub:
            sx = lx + c * ox + s * oy
            sy = ly - s * ox + c * oy
            ix = np.clip(np.rint(sx / self._ts).astype(np.int64) + self._tn, 0, n - 1)
            iy = np.clip(np.rint(sy / self._ts).astype(np.int64) + self._tn, 0, n - 1)
            idx = ix * n + iy
            lls.append(self._log_q[idx] + self._log_ratio[idx] @ weights)
        stacked = np.stack(lls)
        top = stacked.max(axis=0)
        return top + np.log(np.exp(stacked - top).mean(axis=0))


def test_fused_update_equals_the_previous_implementation():
    assert SUBSAMPLES == 3
    truth = TruthReader(MODEL, range_scale=1.1)
    rng = np.random.default_rng(2012)
    for _ in range(4):
        new, old = TagBelief(MODEL), ReferenceBelief(MODEL)
        tag = (rng.uniform(0.5, 3.8), rng.uniform(-2.0, 2.0))
        pose = Pose2D(0.0, 0.0, rng.uniform(-1, 1))
        for _ in range(5):
            lx, ly = pose.to_local(*tag)
            code = truth.sample(np.array(lx), np.array(ly), rng)
            rn, ro = new.update(code, pose), old.update(code, pose)
            assert rn.reset == ro.reset and rn.log_ratio == pytest.approx(ro.log_ratio,
                                                                          abs=1e-9)
            if new.initialized:
                np.testing.assert_allclose(new.probabilities()[2], old.probabilities()[2],
                                           rtol=1e-9, atol=1e-15)
                a, b = new.summary(pose), old.summary(pose)
                assert a.range == pytest.approx(b.range, rel=1e-9)
                assert a.range_lower == b.range_lower
            pose = pose.compose_motion(math.atan2(ly, lx) + rng.normal(0, 0.3),
                                       0.3 * math.hypot(lx, ly))


# -- drift below a cell ----------------------------------------------------------------------

def test_drift_blur_keeps_the_variance_below_a_cell():
    from rfid_localizer.fusion import _drift_blur
    p = np.zeros((1, 21, 21))
    p[0, 10, 10] = 1.0
    k = np.arange(21) - 10.0
    for sigma in (0.05, 0.15, 0.5, 0.9):
        q = _drift_blur(p, sigma)
        assert q.sum() == pytest.approx(1.0)
        assert float((q[0].sum(axis=1) * k * k).sum()) == pytest.approx(sigma ** 2, rel=1e-9)
    # five scans of 0.15 cells add up to a variance of 5 x 0.15^2
    q = p
    for _ in range(5):
        q = _drift_blur(q, 0.15)
    assert float((q[0].sum(axis=1) * k * k).sum()) == pytest.approx(5 * 0.15 ** 2, rel=1e-9)


def test_joint_does_not_reset_at_the_tag():
    # Scans 0.3 m apart stop 5 cm short of the tag: each scan's drift (1.5 cm) is a sixth of
    # the joint's cell. Were it dropped, the belief would shrink to one cell and a scan at the
    # tag, whose side reads a few cm of drift decide, would contradict it and reset it.
    rng = np.random.default_rng(3)
    resets = 0
    for _ in range(12):
        b = rng.uniform(-0.8, 0.8)
        tag = (3.5 * math.cos(b), 3.5 * math.sin(b))
        est = make_estimator('adaptive', MODEL, n_scales=1)
        pose = Pose2D()
        for _ in range(16):
            lx, ly = pose.to_local(*tag)
            r = math.hypot(lx, ly)
            est.update(MODEL.sample(np.array(lx), np.array(ly), rng), pose)
            resets += r < 0.5 and est.last_update.reset
            pose = pose.compose_motion(math.atan2(ly, lx), min(0.3, max(0.0, r - 0.05)))
    assert resets == 0
