import math

import numpy as np
import pytest

from rfid_core.readers import PAPER, reader_model
from rfid_core.units import paper_xy_to_base
from rfid_eval.evaluate import Evaluator, main, Scenario
from rfid_eval.oracle import cell_bound, OracleEstimator
from rfid_localizer.codebook import Codebook


@pytest.fixture(scope='module')
def paper():
    model = reader_model(PAPER)
    return model, Codebook.generate(model)


def test_error_is_bounded_by_the_cell_size_there(paper):
    model, cb = paper
    oracle = OracleEstimator(model, cb, np.random.default_rng(3))
    rng = np.random.default_rng(4)
    for _ in range(200):
        r, b = rng.uniform(0.01, 3.9), rng.uniform(-math.pi / 2, math.pi / 2)
        x, y = r * math.cos(b), r * math.sin(b)
        e = oracle.observe(x, y)
        bound = cell_bound(cb, model, x, y)
        assert e.found and 0.0 < bound
        assert math.hypot(e.x - x, e.y - y) <= bound + 1e-12
        assert e.range == pytest.approx(math.hypot(e.x, e.y))
        assert e.range_stddev == pytest.approx(bound / 2) and e.range_lower <= r
    # the bound grows with range: a cell of the 10 cm ring against one of the outer ring
    assert cell_bound(cb, model, 0.05, 0.0) < 0.05 < 0.5 < cell_bound(cb, model, 3.0, 0.0)
    # no cell, no estimate: behind the robot, and beyond the longest read
    assert not oracle.observe(-1.0, 0.0).found
    assert not oracle.observe(4.5, 0.0).found


def test_scale_zero_is_the_truth_and_bad_arguments_are_refused(paper):
    model, cb = paper
    e = OracleEstimator(model, cb, np.random.default_rng(0), scale=0.0).observe(1.2, -0.4)
    assert (e.x, e.y) == pytest.approx((1.2, -0.4))
    for bad in (-1.0, math.inf, True):
        with pytest.raises(ValueError):
            OracleEstimator(model, cb, np.random.default_rng(0), scale=bad)
    with pytest.raises(ValueError):
        OracleEstimator(model, cb, None)
    with pytest.raises(ValueError):
        OracleEstimator(model, cb, np.random.default_rng(0)).observe(math.nan, 0.0)


def test_oracle_from_the_papers_starts_arrives_in_few_windows():
    windows = {}
    for a in (0.3, 0.7):
        s = Scenario(mode='paper', alpha=a, method='oracle', reader=PAPER, gate_heading=False,
                     use_range_lower=False)
        r = Evaluator(s).run(paper_xy_to_base(150.0, 120.0), seed=0)
        assert r.success
        windows[a] = r.windows
    assert windows[0.3] > windows[0.7]


def test_evaluator_command_line_takes_oracle_and_reader(capsys):
    assert main(['--paper-target', '150', '50', '--mode', 'paper', '--method', 'oracle',
                 '--reader', 'paper', '--no-gate-heading', '--no-use-range-lower',
                 '--quiet']) == 0
    assert '"successes": 1' in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(['--reader', 'nope'])
    with pytest.raises(SystemExit):
        main(['--method', 'oracle', '--oracle-error', '-1'])
