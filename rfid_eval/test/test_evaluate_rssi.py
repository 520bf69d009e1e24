"""RSSI in the headless evaluator: the truth reader's RSSI reaches the localizer, and a run
with RSSI reads the same codes as one without."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rfid_core.reader_truth import TruthReader
from rfid_core.sensor_model import RangeTableModel
from rfid_eval.evaluate import Evaluator, main, Scenario, truth_rng, with_rssi_stream
from rfid_eval.montecarlo import STRATEGIES

TARGET = (1.6, 0.4)


@pytest.mark.parametrize('truth', ['nominal', 'scale:1.2', 'realistic'])
def test_the_rssi_stream_leaves_the_codes_and_the_reads_stream_alone(truth):
    ev = Evaluator(Scenario(truth=truth, p_miss=0.05))
    model = ev.truth(truth_rng(3))
    reader = with_rssi_stream(model, np.random.default_rng(99))
    x = np.linspace(-1.0, 4.0, 200)
    y = np.linspace(-2.0, 2.0, 200)
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    for _ in range(3):
        code = model.sample(x, y, a)
        code2, rssi = reader.sample_with_rssi(x, y, b)
        assert np.array_equal(code, code2)
        assert np.all(np.isnan(rssi[~code2]))
        found = rssi[code2]
        assert found.size and np.all(found == np.rint(found))
    assert a.random() == b.random()  # the reads' stream is where it would be without RSSI


def test_rssi_reaches_the_localizer():
    runs = {}
    for rssi in (False, True):
        ev = Evaluator(Scenario(rssi=rssi, max_windows=1))
        runs[rssi] = ev.run(TARGET, seed=4)
    without, with_rssi = runs[False].log[0], runs[True].log[0]
    # the same first scan; its RSSI narrows the range the planner is given
    assert with_rssi.est_range_stddev < 0.8 * without.est_range_stddev
    true_range = math.hypot(*TARGET)
    assert abs(with_rssi.est_range - true_range) < abs(without.est_range - true_range) + 0.05


def test_rssi_needs_a_fused_localizer():
    for method in ('grid', 'ml'):
        with pytest.raises(ValueError, match='rssi needs'):
            Evaluator(Scenario(method=method, rssi=True))
    with pytest.raises(ValueError, match='bool'):
        Evaluator(Scenario(rssi=1))


def test_a_plain_model_gets_rssi_too():
    model = RangeTableModel()
    reader = with_rssi_stream(model, np.random.default_rng(0))
    assert isinstance(reader, TruthReader)
    code, rssi = reader.sample_with_rssi(np.array([1.5]), np.array([0.0]),
                                         np.random.default_rng(1))
    assert code.any() and np.all(np.isfinite(rssi[code]))


def test_command_line_rssi(tmp_path, capsys):
    out = tmp_path / 'run.json'
    assert main(['--target', *map(str, TARGET), '--rssi', '--quiet', '--max-windows', '2',
                 '--json', str(out)]) == 0
    assert json.loads(out.read_text())['scenario']['rssi'] is True
    with pytest.raises(SystemExit):
        main(['--target', '1', '0', '--rssi', '--method', 'grid', '--quiet'])
    capsys.readouterr()


def test_monte_carlo_has_strategies_with_and_without_rssi():
    settings = {s.name: dict(s.settings) for s in STRATEGIES}
    for method in ('fused', 'adaptive'):
        plain = settings[f'active {method}']
        assert not plain.get('rssi', False) and plain['method'] == method
        assert settings[f'active {method}, rssi'] == {**plain, 'rssi': True}
