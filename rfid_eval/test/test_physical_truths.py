"""The physical readers in the evaluator and the Monte Carlo."""

import numpy as np
import pytest

from rfid_eval.evaluate import Evaluator, Scenario
from rfid_eval.montecarlo import PRESETS, run_benchmark, strategy_by_name
from rfid_eval.truths import parse_truth, PHYSICAL
from rfid_sim.physical_reader import PhysicalFamily, PhysicalReader


def test_specs_parse_on_their_own_only():
    assert PHYSICAL == ('physical-careful', 'physical-typical', 'physical-cluttered')
    assert [t.name for t in parse_truth('physical-typical')] == ['physical-typical']
    with pytest.raises(ValueError, match='on its own'):
        parse_truth('physical-typical+scale:0.8')
    with pytest.raises(ValueError, match='unknown truth term'):
        parse_truth('physical-lab')


def test_the_evaluator_draws_a_physical_reader_per_run():
    ev = Evaluator(Scenario(truth='physical-cluttered'))
    assert isinstance(ev.truth, PhysicalFamily)
    a, b = ev.truth_of(0), ev.truth_of(1)
    assert isinstance(a, PhysicalReader) and a != b and a == ev.truth_of(0)
    assert a.plan == ev.belief.plan
    with pytest.raises(ValueError, match='mismatch'):
        Evaluator(Scenario(truth='physical-typical', mismatch=0.1))


def test_reads_with_rssi_are_the_reads_without_it():
    ev_rssi = Evaluator(Scenario(truth='physical-typical'))
    ev_none = Evaluator(Scenario(truth='physical-typical', rssi=False))
    s1, s2 = ev_rssi.sensing(3), ev_none.sensing(3)
    x, y = np.array([1.2]), np.array([0.3])
    c1, rssi = s1.reader.sample_with_rssi(x, y, s1.rng)
    c2 = s2.truth.sample(x, y, s2.rng)
    assert np.array_equal(c1, c2)
    assert np.array_equal(np.isfinite(rssi), c1)


def test_monte_carlo_presets_run_the_default_on_them():
    for name in PHYSICAL:
        assert PRESETS[name].truth == name
    out = run_benchmark(PRESETS['physical-careful'], [strategy_by_name('default, offset learnt')],
                        2, workers=1)
    runs = out['default, offset learnt']
    assert len(runs) == 2 and all(r.windows >= 1 for r in runs)
    assert all(1 <= len(r.last_ranges) <= 2 and not r.log for r in runs)
    again = run_benchmark(PRESETS['physical-careful'],
                          [strategy_by_name('default, offset learnt')], 2, workers=1)
    assert [r.closest_approach for r in runs] == [
        r.closest_approach for r in again['default, offset learnt']]


def _run(*windows):
    from rfid_core.run_record import WindowRecord
    from rfid_eval.evaluate import RunResult
    r = RunResult((1.0, 0.0), 0)
    r.log = [WindowRecord(k, 0.0, k, est, 0.0, sd, 0.0, 0.0, 0.0, 0.0, 0.0, true, 0.0,
                          (0.0, 0.0, 0.0)) for k, (est, sd, true) in enumerate(windows)]
    return r


def test_range_coverage_counts_the_last_windows():
    from rfid_eval.evaluate import range_coverage
    runs = [
        # the first window is left out (last two only); then inside 1 sigma, inside 2
        _run((5.0, 0.1, 1.0), (1.05, 0.1, 1.0), (0.85, 0.1, 1.0)),
        # outside 2 sigma; no stddev (left out)
        _run((0.64, 0.07, 0.34), (0.5, float('nan'), 0.3)),
    ]
    cov = range_coverage(runs)
    assert cov['n'] == 3
    assert cov['1sigma'] == pytest.approx(1 / 3)
    assert cov['2sigma'] == pytest.approx(2 / 3)
    assert range_coverage(runs, last=3)['n'] == 4
    # a batch's run keeps its last two windows without the log
    kept = _run()
    kept.last_ranges = ((1.05, 0.1, 1.0), (0.5, 0.05, 0.3))
    cov = range_coverage([kept])
    assert cov['n'] == 2 and cov['1sigma'] == 0.5 and cov['2sigma'] == 0.5
