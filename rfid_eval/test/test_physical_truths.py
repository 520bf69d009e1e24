"""The physical readers in the evaluator and the Monte Carlo."""

import numpy as np
import pytest

from rfid_core.physical_reader import PhysicalFamily, PhysicalReader
from rfid_eval.evaluate import Evaluator, Scenario
from rfid_eval.montecarlo import PRESETS, run_benchmark, strategy_by_name
from rfid_eval.truths import parse_truth, PHYSICAL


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
    again = run_benchmark(PRESETS['physical-careful'],
                          [strategy_by_name('default, offset learnt')], 2, workers=1)
    assert [r.closest_approach for r in runs] == [
        r.closest_approach for r in again['default, offset learnt']]
