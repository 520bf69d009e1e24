"""The fast fused and joint updates against straightforward implementations of the same filter.

The references evaluate every sub-sample of every cell from the full per-read tables (no
atoms, no shortcut for cells inside one atom), build the joint's area-averaged code table
with a filter over the whole table, and summarise with plain sums and a full sort.

Tolerances: the fused belief is float64 and its fast path takes the very same values (an
atom's row is the table's row at its points), so only summation order differs: rtol 1e-9.
The joint is float32 (as before): its code table differs from the filtered one by float32
rounding of values of magnitude up to ~50 (log-likelihoods), i.e. ~1e-5 relative in the
likelihood, compounded over a few scans: rtol 1e-4, atol 1e-8 of the total mass (a cell's
floor share is ~1e-9 x its scale's prior).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import correlate1d, uniform_filter

from rfid_core.equivalent_models import rssi_model_for
from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import range_table_for_levels, RangeTableModel, ScanPlan
from rfid_localizer import fusion
from rfid_localizer.fusion import (
    _drift_blur,
    BeliefSummary,
    check_rssi,
    FusionConfig,
    ScaleBelief,
    SUBSAMPLES,
    TagBelief,
    UpdateResult,
    weighted_quantile,
)
from rfid_sim.truth_readers import TruthReader

MODEL = RangeTableModel(p_miss=0.02, p_false=0.01)


def plan_model(levels: int, **kwargs) -> RangeTableModel:
    plan = ScanPlan(intensities_db=tuple(float(v) for v in np.linspace(3.0, 12.0, levels)))
    return RangeTableModel(plan, ranges=tuple(float(v) for v in np.linspace(1.0, 4.0, levels)),
                           p_miss=0.02, p_false=0.01, **kwargs)


def plain_summary(belief, pose, lower_quantile=0.02):
    dx = belief._centre_xy()[0] + belief._dx - pose.x
    dy = belief._centre_xy()[1] + belief._dy - pose.y
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    p = belief._pxy()
    mx, my = float((p * lx).sum()), float((p * ly).sum())
    ex, ey = lx - mx, ly - my
    sxx, sxy, syy = (float((p * ex * ex).sum()), float((p * ex * ey).sum()),
                     float((p * ey * ey).sum()))
    rng, brg = math.hypot(mx, my), math.atan2(my, mx)
    ranges = np.hypot(lx, ly)
    r_sd = math.sqrt(float((p * (ranges - rng) ** 2).sum()))
    lower = max(0.0, weighted_quantile(ranges, p, lower_quantile) - 0.5 * belief.cs)
    db = (np.arctan2(ly, lx) - brg + np.pi) % (2.0 * np.pi) - np.pi
    b_sd = math.sqrt(float((p * db * db).sum()))
    return BeliefSummary(mx, my, rng, brg, r_sd, b_sd, ((sxx, sxy), (sxy, syy)), lower)


class ReferenceBelief(TagBelief):
    """Every sub-sample of every cell looks up all the reads."""

    def _scan_log_likelihood(self, code, pose, rssi=None):
        dx = self._centre_xy()[0] + self._dx - pose.x
        dy = self._centre_xy()[1] + self._dy - pose.y
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        n = 2 * self._tn + 1
        weights = code.reshape(-1).astype(float)
        lls = []
        for ox, oy in self._sub:
            sx = lx + c * ox + s * oy
            sy = ly - s * ox + c * oy
            ix = np.clip(np.rint(sx / self._ts).astype(np.int64) + self._tn, 0, n - 1)
            iy = np.clip(np.rint(sy / self._ts).astype(np.int64) + self._tn, 0, n - 1)
            idx = ix * n + iy
            lls.append(self._log_q[idx] + (self._log_ratio[idx] * weights).sum(axis=-1))
        stacked = np.stack(lls)
        top = stacked.max(axis=0)
        return top + np.log(np.exp(stacked - top).mean(axis=0))

    def summary(self, pose, lower_quantile=0.02):
        return plain_summary(self, pose, lower_quantile)


class ReferenceScaleBelief(ScaleBelief):
    """The joint with its code table filtered over the whole table, summarised plainly."""

    def _smoothed_code_table(self, code):
        n = 2 * self._tn + 1
        ll = (self._log_q + (self._log_ratio * code.reshape(-1)).sum(axis=1)).reshape(n, n)
        top = float(ll.max())
        lik = uniform_filter(np.exp(ll - top), SUBSAMPLES, mode='nearest')
        return (top + np.log(np.maximum(lik, 1e-300))).astype(np.float32).ravel()

    def _likelihood(self, code, pose, rssi):
        # every joint value's log-likelihood looked up, relative to the best one looked up
        ll = self._scan_log_likelihood(code, pose, rssi)
        ll -= ll.max()
        np.putmask(ll, ll < -87.0, -np.inf)
        return np.exp(ll, dtype=np.float32)

    def update(self, code, pose, rssi=None):
        # float32 products, float32 sums, as the joint was first written
        self._moments_cache = None
        self._pxy_cache = self._ps_cache = None
        c = self.model.plan.validate_code(code)
        rssi = check_rssi(self.model.plan, rssi)
        reset, log_ratio = False, 0.0
        if self._p is None:
            if not c.any():
                return UpdateResult(False, False, 0.0)
            self._recentre(pose)
            self._p = self._fresh.copy()
            lik = self._likelihood(c, pose, rssi)
        else:
            self._predict(pose)
            lik = self._likelihood(c, pose, rssi)
            ev_pred = float((self._p.astype(float) * lik).sum())
            ev_fresh = float((self._fresh.astype(float) * lik).sum())
            log_ratio = math.log(max(ev_pred, 1e-300)) - math.log(max(ev_fresh, 1e-300))
            reset = log_ratio < -self.config.reset_log_ratio
            if reset:
                if not c.any():
                    self.reset()
                    return UpdateResult(False, True, log_ratio)
                self._p = self._fresh.copy()
        self._pose = pose
        self._p *= lik
        self._p /= float(self._p.sum())
        self._mean_range = math.hypot(*self._moments(pose)[:2])
        return UpdateResult(True, reset, log_ratio)

    def summary(self, pose, lower_quantile=0.02):
        return plain_summary(self, pose, lower_quantile)


def compare(new, old, model, truth, rng, scans=6, rtol=1e-9, atol=1e-15, joint=False,
            rssi=None):
    """Feed both the same scans along a wandering approach; assert they agree."""
    tag = (rng.uniform(0.5, 3.8), rng.uniform(-2.0, 2.0))
    pose = Pose2D(0.0, 0.0, rng.uniform(-1.0, 1.0))
    resets = 0
    for _ in range(scans):
        lx, ly = pose.to_local(*tag)
        code = truth.sample(np.array(lx), np.array(ly), rng)
        obs = None if rssi is None else rssi.sample(np.array(lx), np.array(ly), code, rng)
        rn, ro = new.update(code, pose, obs), old.update(code, pose, obs)
        assert rn.initialized == ro.initialized
        assert rn.reset == ro.reset
        resets += rn.reset
        assert rn.log_ratio == pytest.approx(ro.log_ratio, abs=1e-6 if joint else 1e-9)
        if new.initialized:
            pn, po = new.probabilities()[2], old.probabilities()[2]
            np.testing.assert_allclose(pn, po, rtol=rtol, atol=atol)
            if joint:
                np.testing.assert_allclose(new._p, old._p, rtol=rtol, atol=atol)
            a, b = new.summary(pose), old.summary(pose)
            for f in ('x', 'y', 'range', 'bearing', 'range_stddev', 'bearing_stddev'):
                assert getattr(a, f) == pytest.approx(getattr(b, f), rel=rtol * 10, abs=1e-9)
            # the quantile picks a cell's range: equal, or (float32 ties) a neighbour's
            assert a.range_lower == pytest.approx(b.range_lower, abs=1e-9 if not joint
                                                  else 0.5 * new.cs)
        pose = pose.compose_motion(math.atan2(ly, lx) + rng.normal(0.0, 0.3),
                                   0.3 * math.hypot(lx, ly))
    return resets


@pytest.mark.parametrize('levels', [4, 8])
def test_fused_update_equals_the_straightforward_one(levels):
    model = MODEL if levels == 4 else plan_model(levels)
    truth = TruthReader(model, range_scale=1.1)
    rng = np.random.default_rng(40 + levels)
    for _ in range(4):
        compare(TagBelief(model), ReferenceBelief(model), model, truth, rng)


def test_fused_resets_are_the_same():
    # a tag that jumps: the belief built on the first position is contradicted
    rng = np.random.default_rng(5)
    new, old = TagBelief(MODEL), ReferenceBelief(MODEL)
    pose = Pose2D()
    seen = 0
    for tag in ((0.6, -0.5), (0.6, -0.5), (0.6, -0.5), (1.2, 3.0), (1.2, 3.0), (0.6, -0.5)):
        code = MODEL.sample(np.array(tag[0]), np.array(tag[1]), rng)
        rn, ro = new.update(code, pose), old.update(code, pose)
        assert (rn.reset, rn.initialized) == (ro.reset, ro.initialized)
        assert rn.log_ratio == pytest.approx(ro.log_ratio, abs=1e-9)
        seen += rn.reset
        if new.initialized:
            np.testing.assert_allclose(new.probabilities()[2], old.probabilities()[2],
                                       rtol=1e-9, atol=1e-15)
    assert seen >= 1


def test_smooth_model_takes_the_full_table_and_agrees():
    model = RangeTableModel(p_miss=0.02, p_false=0.01, edge_width=0.1)
    belief = TagBelief(model, FusionConfig(cell_size=0.1))
    assert not belief._tables.atoms
    compare(belief, ReferenceBelief(model, FusionConfig(cell_size=0.1)), model, model,
            np.random.default_rng(3), scans=4)


@pytest.mark.parametrize('levels', [4, 8])
def test_joint_update_equals_the_straightforward_one(levels):
    model = MODEL if levels == 4 else plan_model(levels)
    cfg = FusionConfig(learn_scale=True)
    rng = np.random.default_rng(60 + levels)
    for s_true in (0.8, 1.2):
        truth = TruthReader(model, range_scale=s_true)
        compare(ScaleBelief(model, cfg), ReferenceScaleBelief(model, cfg), model, truth, rng,
                scans=8, rtol=1e-4, atol=1e-8, joint=True)


@pytest.mark.parametrize('levels', [4, 6, 8])
def test_atoms_grow_with_the_levels_not_with_the_codes(levels):
    # a code's likelihood costs atoms x reads: the atoms must stay few as levels are added
    model = plan_model(levels)
    belief = TagBelief(model)
    atoms = belief._tables.u_log_q.size
    assert belief._tables.atoms and atoms <= 8 * levels + 1
    # and every table point's atom row is its row of the per-read tables
    t = belief._tables
    pts = np.random.default_rng(1).integers(0, t.log_q.size, 2000)
    np.testing.assert_array_equal(t.u_log_q[t.atom[pts]], t.log_q[pts])
    np.testing.assert_array_equal(t.u_log_ratio[t.atom[pts]], t.log_ratio[pts])


def level_model(levels: int) -> RangeTableModel:
    """The system's plan of ``levels`` power levels (8: ranges down to 0.25 m)."""
    return range_table_for_levels(levels, p_miss=0.02, p_false=0.01)


def test_fused_update_equals_the_straightforward_one_on_the_system_levels():
    model = level_model(8)
    truth = TruthReader(model, range_scale=1.1)
    rng = np.random.default_rng(48)
    for _ in range(3):
        compare(TagBelief(model), ReferenceBelief(model), model, truth, rng)


@pytest.mark.parametrize('s_true', [0.8, 1.0, 1.2])
def test_joint_update_equals_the_straightforward_one_on_the_system_levels(s_true):
    # the fast joint takes its likelihood from the linear code table: check that it did
    model = level_model(8)
    cfg = FusionConfig(learn_scale=True)
    rng = np.random.default_rng(70)
    new = ScaleBelief(model, cfg)
    compare(new, ReferenceScaleBelief(model, cfg), model, TruthReader(model, range_scale=s_true),
            rng, scans=8, rtol=1e-4, atol=1e-8, joint=True)
    assert new._lin_tables


def test_joint_log_path_equals_the_straightforward_one(monkeypatch):
    # the log-domain path (taken when the best value looked up is far below the linear
    # table's best, or with RSSI) on its own
    monkeypatch.setattr(fusion, 'LINEAR_LOOKUP_MIN', 2.0)
    cfg = FusionConfig(learn_scale=True)
    rng = np.random.default_rng(71)
    compare(ScaleBelief(MODEL, cfg), ReferenceScaleBelief(MODEL, cfg), MODEL,
            TruthReader(MODEL, range_scale=1.1), rng, scans=6, rtol=1e-4, atol=1e-8, joint=True)


def test_joint_with_rssi_equals_the_straightforward_one():
    cfg = FusionConfig(learn_scale=True, use_rssi=True)
    rng = np.random.default_rng(72)
    compare(ScaleBelief(MODEL, cfg), ReferenceScaleBelief(MODEL, cfg), MODEL, MODEL, rng,
            scans=6, rtol=1e-4, atol=1e-8, joint=True, rssi=rssi_model_for(MODEL))


def test_joint_first_scans_and_resets_are_the_same():
    # no belief from an all-false first scan; a tag that jumps resets both; an all-false
    # scan that contradicts the belief drops it, and the next scan starts afresh
    rng = np.random.default_rng(9)
    cfg = FusionConfig(learn_scale=True)
    new, old = ScaleBelief(MODEL, cfg), ReferenceScaleBelief(MODEL, cfg)
    pose = Pose2D()
    none = np.zeros(MODEL.plan.shape, dtype=bool)
    rn, ro = new.update(none, pose), old.update(none, pose)
    assert not rn.initialized and not ro.initialized and not new.initialized
    seen = dropped = 0
    tags = ((0.6, -0.5), (0.6, -0.5), (0.6, -0.5), (1.2, 3.0), (1.2, 3.0), (0.5, 0.0), None,
            (0.6, -0.5), (0.6, -0.5))
    for tag in tags:
        code = none if tag is None else MODEL.sample(np.array(tag[0]), np.array(tag[1]), rng)
        if tag is None:
            # a scan that misses a tag held right in front: contradicts the belief
            assert new.initialized
        rn, ro = new.update(code, pose), old.update(code, pose)
        assert (rn.reset, rn.initialized) == (ro.reset, ro.initialized)
        assert rn.log_ratio == pytest.approx(ro.log_ratio, abs=1e-6)
        seen += rn.reset
        dropped += rn.reset and not rn.initialized
        if new.initialized:
            np.testing.assert_allclose(new._p, old._p, rtol=1e-4, atol=1e-8)
            ps_new, ps_old = new.scale_summary(), old.scale_summary()
            np.testing.assert_allclose(ps_new.probabilities, ps_old.probabilities, rtol=1e-4,
                                       atol=1e-8)
    assert seen >= 1


@pytest.mark.parametrize('sigma', [0.05, 0.3, 0.9])
def test_drift_blur_by_slices_equals_the_filter(sigma):
    # the sub-cell blur's three taps by slices are scipy's correlate1d (mode constant)
    p = np.random.default_rng(2).random((3, 40, 40)).astype(np.float32)
    a = 0.5 * sigma * sigma
    w = np.array([a, 1.0 - 2.0 * a, a])
    ref = correlate1d(correlate1d(p, w, axis=-1, mode='constant'), w, axis=-2, mode='constant')
    out = _drift_blur(p, sigma)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, ref, rtol=1e-6, atol=0.0)
