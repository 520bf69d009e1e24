"""RSSI in the headless evaluator: the truth reader's RSSI reaches the localizer, and a run
with RSSI reads the same codes as one without."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rfid_core.sensor_model import RangeTableModel
from rfid_eval.evaluate import Evaluator, main, Scenario, truth_rng, with_rssi_stream
from rfid_eval.montecarlo import STRATEGIES
from rfid_sim.truth_readers import TruthReader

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
        # the fixed model's belief (no false reads), where one scan's RSSI shows most
        ev = Evaluator(Scenario(method='fused', belief_p_false=None, rssi=rssi, max_windows=1))
        runs[rssi] = ev.run(TARGET, seed=4)
    without, with_rssi = runs[False].log[0], runs[True].log[0]
    # the same first scan; its RSSI narrows the range the planner is given
    assert with_rssi.est_range_stddev < 0.8 * without.est_range_stddev
    true_range = math.hypot(*TARGET)
    assert abs(with_rssi.est_range - true_range) < abs(without.est_range - true_range) + 0.05


def test_only_a_fused_localizer_uses_rssi():
    for method in ('grid', 'ml'):
        with_rssi = Evaluator(Scenario(method=method, rssi=True, max_windows=3))
        without = Evaluator(Scenario(method=method, rssi=False, max_windows=3))
        assert not with_rssi.uses_rssi
        a, b = with_rssi.run(TARGET, seed=2), without.run(TARGET, seed=2)
        assert [w.est_range for w in a.log] == [w.est_range for w in b.log]
    assert Evaluator(Scenario()).uses_rssi  # the default: adaptive, with RSSI
    with pytest.raises(ValueError, match='bool'):
        Evaluator(Scenario(rssi=1))
    for bad in ({'rssi_offset_db': math.nan}, {'rssi_noise_db': -1.0},
                {'rssi_offset_sigma_db': math.inf}):
        with pytest.raises(ValueError):
            Evaluator(Scenario(**bad))


def test_a_module_offset_moves_the_reported_rssi():
    model = RangeTableModel()
    x, y = np.array([1.0]), np.array([0.0])
    plain = with_rssi_stream(model, np.random.default_rng(0), noise_db=0.0)
    shifted = with_rssi_stream(model, np.random.default_rng(0), offset_db=6.0, noise_db=0.0)
    _, a = plain.sample_with_rssi(x, y, np.random.default_rng(1))
    _, b = shifted.sample_with_rssi(x, y, np.random.default_rng(1))
    found = np.isfinite(a)
    assert found.any() and np.array_equal(b[found], a[found] + 6.0)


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
    assert main(['--target', *map(str, TARGET), '--no-rssi', '--quiet', '--max-windows', '2',
                 '--json', str(out)]) == 0
    assert json.loads(out.read_text())['scenario']['rssi'] is False
    for bad in (['--rssi-offset', 'nan'], ['--belief-p-false', '0.7']):
        with pytest.raises(SystemExit):
            main(['--target', '1', '0', '--quiet', *bad])
    capsys.readouterr()


def test_monte_carlo_has_strategies_with_and_without_rssi():
    settings = {s.name: dict(s.settings) for s in STRATEGIES}
    assert settings['default'] == {} and settings['default, no rssi'] == {'rssi': False}
    for method in ('fused', 'adaptive'):
        plain = settings[f'active {method}']
        assert not plain.get('rssi', False) and plain['method'] == method
        assert settings[f'active {method}, rssi'] == {**plain, 'rssi': True}
