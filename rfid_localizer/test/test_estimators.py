from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.kinematics import Pose2D
from rfid_core.sensor_model import LinkBudgetModel, RangeTableModel, ScanPlan
from rfid_localizer.codebook import Codebook
from rfid_localizer.estimators import make_estimator, METHODS


@pytest.fixture(scope='module')
def model():
    return RangeTableModel(p_miss=0.05, p_false=0.01)


@pytest.fixture(scope='module')
def book(model):
    return Codebook.generate(model, dr=0.02, dbearing=math.radians(1.0))


def test_grid_reports_the_cell_nominal_point(model, book):
    est = make_estimator('grid', model, book)
    for cell in book.cells:
        e = est.update(np.array(cell.code), None)
        assert e.found and e.exact and e.cell == cell.index
        assert (e.range, e.bearing, e.x, e.y) == (cell.range, cell.bearing, cell.x, cell.y)
        assert e.range_stddev == cell.range_stddev
        assert e.code == cell.code


@pytest.mark.parametrize('method', METHODS)
def test_all_false_is_not_found(method, model, book):
    e = make_estimator(method, model, book).update(np.zeros((4, 3), dtype=bool), Pose2D())
    assert not e.found and e.cell == -1 and math.isnan(e.range)


def test_ml_lands_inside_the_code_region(model, book):
    est = make_estimator('ml', model, book)
    rng = np.random.default_rng(11)
    for _ in range(30):
        r, b = rng.uniform(0.1, 3.9), rng.uniform(-1.5, 1.5)
        code = model.expected_code(np.array(r * math.cos(b)), np.array(r * math.sin(b)))
        e = est.update(code)
        # the maximum-likelihood point of a noise-free code is one that produces it
        assert np.array_equal(model.expected_code(np.array(e.x), np.array(e.y)), code)
        assert e.range == pytest.approx(math.hypot(e.x, e.y))
        assert e.exact and e.range_stddev > 0


def test_ml_with_a_soft_model_beats_chance():
    model = LinkBudgetModel(p_miss=0.02, p_false=0.005)
    est = make_estimator('ml', model, dr=0.04, dbearing=math.radians(2.0))
    rng = np.random.default_rng(12)
    errors, spreads = [], []
    for _ in range(60):
        r, b = rng.uniform(0.3, 3.0), rng.uniform(-0.7, 0.7)
        x, y = r * math.cos(b), r * math.sin(b)
        e = est.update(model.sample(np.array(x), np.array(y), rng))
        if e.found:
            errors.append(math.hypot(e.x - x, e.y - y))
            spreads.append(math.hypot(e.range_stddev, e.range * e.bearing_stddev))
    assert len(errors) >= 50
    assert np.median(errors) < 0.6
    # the reported spread is the right order of magnitude for the error
    assert 0.3 < np.median(errors) / np.median(spreads) < 3.0


def approach_errors(method, model, book, n_runs=25, seed=21):
    rng = np.random.default_rng(seed)
    errors = np.full((n_runs, 3), np.nan)
    for k in range(n_runs):
        est = make_estimator(method, model, book)
        tag = (rng.uniform(2.0, 3.5), rng.uniform(-1.0, 1.0))
        pose = Pose2D()
        for step in range(3):
            lx, ly = pose.to_local(*tag)
            e = est.update(model.sample(np.array(lx), np.array(ly), rng), pose)
            if e.found:
                errors[k, step] = math.hypot(e.x - lx, e.y - ly) / math.hypot(lx, ly)
            # drive a third of the way along the true line of sight
            pose = pose.compose_motion(math.atan2(ly, lx), math.hypot(lx, ly) / 3.0)
    return errors


def test_fused_error_shrinks_along_an_approach(model, book):
    errors = approach_errors('fused', model, book)
    med = np.nanmedian(errors, axis=0)
    assert med[2] < med[0]
    grid = np.nanmedian(approach_errors('grid', model, book), axis=0)
    # by the third scan the fused relative error is no worse than a single grid scan's
    assert med[2] <= grid[2] + 0.02


def test_fused_reset_and_no_odometry(model, book):
    est = make_estimator('fused', model, book)
    code = model.expected_code(np.array(1.5), np.array(0.2))
    a = est.update(code, None)
    b = est.update(code, None)
    assert a == b  # without odometry each scan stands alone
    est.update(code, Pose2D())
    c = est.update(code, Pose2D())
    assert c.range_stddev < a.range_stddev  # fused twice with odometry: tighter
    est.reset()
    assert est.update(code, Pose2D()) == a


@pytest.mark.parametrize('method,params', [('kalman', {}), ('grid', {'dr': 0.1}),
                                           ('ml', {'dr': -1.0}), ('fused', {'floor': 2.0}),
                                           ('fused', {'cell': 0.1})])
def test_bad_construction_refused(method, params, model, book):
    with pytest.raises(ValueError):
        make_estimator(method, model, book, **params)


def test_bad_updates_refused(model, book):
    est = make_estimator('grid', model, book)
    with pytest.raises(ValueError):
        est.update(np.zeros(5))
    with pytest.raises(ValueError):
        est.update(np.zeros((4, 3)), odom_pose=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        est.update(np.zeros((4, 3)), odom_pose=Pose2D(0.0, math.inf, 0.0))
    other_plan = ScanPlan(intensities_db=(1.0, 2.0, 3.0, 4.0))
    other = Codebook.generate(RangeTableModel(other_plan), dr=0.05, dbearing=0.05)
    with pytest.raises(ValueError):
        make_estimator('grid', model, other)
