from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from rfid_core.sensor_model import LinkBudgetModel, model_from_params, RangeTableModel
from rfid_localizer.calibration import (
    empirical_codebook,
    fit_model,
    load_params_yaml,
    main,
    read_recordings,
    Recordings,
    write_params_yaml,
    write_recordings,
)
from rfid_localizer.codebook import Codebook

TRUE_RANGES = (0.8, 1.7, 2.6, 3.5)


def simulate(model, n, seed, r_max=4.5):
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(0.0, r_max ** 2, n))
    b = rng.uniform(-math.pi, math.pi, n)
    x, y = r * np.cos(b), r * np.sin(b)
    return Recordings(x, y, model.sample(x, y, rng))


@pytest.mark.parametrize('seed', [0, 1])
def test_recovers_range_table_ranges(seed):
    truth = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.05, p_false=0.02)
    rec = simulate(truth, 3000, seed)
    result = fit_model(rec, RangeTableModel())  # starts from the default 1, 2, 3, 4 m
    fitted = result.model
    assert isinstance(fitted, RangeTableModel)
    np.testing.assert_allclose(fitted.ranges, TRUE_RANGES, atol=0.04)
    assert fitted.beam_half_width == pytest.approx(math.pi / 4, abs=0.03)
    assert fitted.p_miss == pytest.approx(0.05, abs=0.02)
    assert fitted.p_false == pytest.approx(0.02, abs=0.01)
    assert result.neg_log_likelihood < result.initial_neg_log_likelihood


def test_fit_only_selected_parameters():
    truth = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.05)
    rec = simulate(truth, 3000, 3)
    fitted = fit_model(rec, RangeTableModel(p_miss=0.05), fit=['ranges']).model
    assert fitted.beam_half_width == math.pi / 4 and fitted.p_miss == 0.05
    np.testing.assert_allclose(fitted.ranges, TRUE_RANGES, atol=0.05)
    with pytest.raises(ValueError):
        fit_model(rec, RangeTableModel(), fit=['softness_db'])


def test_link_budget_fit_improves_likelihood():
    truth = LinkBudgetModel(offset_dbm=3.0, p_miss=0.03, p_false=0.01)
    rec = simulate(truth, 1500, 4)
    result = fit_model(rec, LinkBudgetModel(), fit=['offset_dbm', 'p_miss', 'p_false'])
    assert result.model.offset_dbm == pytest.approx(3.0, abs=0.5)
    assert result.neg_log_likelihood < result.initial_neg_log_likelihood


def test_csv_round_trip_and_bad_files(tmp_path):
    truth = RangeTableModel(ranges=TRUE_RANGES)
    rec = simulate(truth, 50, 5)
    path = tmp_path / 'rec.csv'
    write_recordings(path, rec)
    header = path.read_text().splitlines()[0]
    assert header == 'x,y,' + ','.join(f's{k}' for k in range(12))
    again = read_recordings(path)
    np.testing.assert_array_equal(again.codes, rec.codes)
    np.testing.assert_allclose(again.x, rec.x)
    lines = path.read_text().splitlines()
    bad = {
        'header.csv': ['x,y,z'] + lines[1:],
        'flag.csv': [lines[0], lines[1].rsplit(',', 1)[0] + ',2'],
        'short.csv': [lines[0], '1.0,2.0,1'],
        'nan.csv': [lines[0], 'nan,0' + ',0' * 12],
        'empty.csv': [lines[0]],
    }
    for name, content in bad.items():
        (tmp_path / name).write_text('\n'.join(content) + '\n')
        with pytest.raises(ValueError):
            read_recordings(tmp_path / name)


def test_params_yaml_round_trip(tmp_path):
    model = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.04)
    path = tmp_path / 'params.yaml'
    write_params_yaml(path, model, 'localizer')
    doc = yaml.safe_load(path.read_text())
    assert doc['localizer']['ros__parameters']['ranges'] == list(TRUE_RANGES)
    assert model_from_params(load_params_yaml(path)).to_params() == model.to_params()


def test_empirical_codebook_matches_generated():
    truth = RangeTableModel(ranges=TRUE_RANGES)
    rec = simulate(truth, 4000, 6)
    book = empirical_codebook(rec, truth)
    generated = Codebook.generate(truth, dr=0.02, dbearing=math.radians(1.0))
    assert {c.code for c in book.cells} == {c.code for c in generated.cells}


def test_main_writes_params_and_codebook(tmp_path, capsys):
    truth = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.05, p_false=0.02)
    write_recordings(tmp_path / 'rec.csv', simulate(truth, 4000, 7, r_max=4.0))
    out, cb = tmp_path / 'p.yaml', tmp_path / 'cb.yaml'
    rc = main([str(tmp_path / 'rec.csv'), '--out', str(out), '--codebook', str(cb)])
    assert rc == 0
    fitted = model_from_params(load_params_yaml(out))
    np.testing.assert_allclose(fitted.ranges, TRUE_RANGES, atol=0.05)
    # every real code is a cell; a rare read-error variant may survive as a small one
    generated = {c.code for c in Codebook.generate(truth, dr=0.02, dbearing=0.02).cells}
    empirical = Codebook.from_yaml(cb).cells
    assert generated <= {c.code for c in empirical}
    extras = [c for c in empirical if c.code not in generated]
    assert len(extras) <= 4 and sum(c.frequency for c in extras) < 0.02
    assert main([str(tmp_path / 'missing.csv'), '--out', str(out)]) == 2
    assert 'error' in capsys.readouterr().err
