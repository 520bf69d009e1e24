"""A calibration written by calibrate, loaded as the localizer's prior."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from rfid_core.sensor_model import LinkBudgetModel, RangeTableModel, ScanPlan
from rfid_localizer.calibration import (
    fit_rssi_offset,
    fit_scale,
    load_calibration,
    main,
    read_recordings,
    Recordings,
    scaled_model,
    write_params_yaml,
    write_recordings,
)
from rfid_localizer.localizer_node import build_pipeline, check_params, PARAMS
from rfid_sim.truth_readers import TruthReader

TRUE_RANGES = (0.8, 1.7, 2.6, 3.5)
# The paper's plan (the lists as given), the plan of the recordings here.
VALUES = {**{p.name: p.default for p in PARAMS}, 'sensor.levels': 0}


def simulate(model, n, seed, r_max=4.0):
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(0.0, r_max ** 2, n))
    b = rng.uniform(-math.pi, math.pi, n)
    x, y = r * np.cos(b), r * np.sin(b)
    return Recordings(x, y, model.sample(x, y, rng))


@pytest.mark.parametrize('s_true', [0.85, 1.0, 1.2])
def test_the_scale_of_a_model_is_recovered_with_an_honest_spread(s_true):
    model = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.05, p_false=0.02, edge_width=0.1)
    rec = simulate(TruthReader(model, range_scale=s_true), 600, 2)
    fit = fit_scale(rec, model)
    assert abs(math.log(fit.range_scale / s_true)) <= 3.0 * fit.range_scale_stddev
    assert fit.range_scale_stddev < 0.05
    # fewer recordings pin the scale down less
    few = fit_scale(Recordings(rec.x[:60], rec.y[:60], rec.codes[:60]), model)
    assert few.range_scale_stddev > 1.5 * fit.range_scale_stddev


def test_calibrate_writes_a_calibration_the_localizer_loads(tmp_path, capsys):
    truth = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.05, p_false=0.02)
    write_recordings(tmp_path / 'rec.csv', simulate(truth, 3000, 7))
    out = tmp_path / 'cal.yaml'
    assert main([str(tmp_path / 'rec.csv'), '--out', str(out)]) == 0
    assert 'range scale' in capsys.readouterr().out
    cal = load_calibration(out, ScanPlan())
    np.testing.assert_allclose(cal.model.ranges, TRUE_RANGES, atol=0.05)
    assert cal.range_scale == pytest.approx(1.0, abs=0.03)
    assert 0.0 < cal.range_scale_stddev < 0.05
    # the localizer: the fitted model replaces the parameters' one, the stddev is the prior's
    values = {**VALUES, 'method': 'adaptive', 'calibration_file': str(out)}
    pipeline = build_pipeline(values)
    np.testing.assert_allclose(pipeline.model.ranges, cal.model.ranges)
    assert pipeline.codebook.plan == pipeline.model.plan
    config = pipeline.estimator.belief.config
    assert config.scale_sigma == pytest.approx(max(cal.range_scale_stddev, 0.01))
    b = pipeline.estimator.belief
    assert b.scale_prior[np.argmin(abs(np.log(b.scales)))] == pytest.approx(b.scale_prior.max())
    # without the prior from the file: the parameter's
    own = build_pipeline({**values, 'calibration_scale_prior': False})
    assert own.estimator.belief.config.scale_sigma == VALUES['fusion.scale_sigma']
    np.testing.assert_allclose(own.model.ranges, cal.model.ranges)
    # fused: the model, no scale
    fused = build_pipeline({**values, 'method': 'fused'})
    np.testing.assert_allclose(fused.model.ranges, cal.model.ranges)


def test_a_range_scale_is_folded_into_the_model(tmp_path):
    path = tmp_path / 'cal.yaml'
    write_params_yaml(path, RangeTableModel(edge_width=0.1))
    doc = yaml.safe_load(path.read_text())
    doc['calibration'] = {'range_scale': 1.25, 'range_scale_stddev': 0.1}
    path.write_text(yaml.safe_dump(doc))
    cal = load_calibration(path)
    np.testing.assert_allclose(cal.model.ranges, [1.25, 2.5, 3.75, 5.0])
    assert cal.model.edge_width == pytest.approx(0.125)
    assert cal.range_scale_stddev == 0.1
    link = LinkBudgetModel(softness_db=0.05)
    longer = scaled_model(link, 1.25)
    x = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(longer.p_found(1.25 * x, 0 * x), link.p_found(x, 0 * x),
                               atol=1e-6)


def _write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize('text, reason', [
    ('a: [1, 2', 'not valid YAML'),
    ('- 1\n- 2\n', 'expected a mapping'),
    ('calibration: {range_scale: 1.0}\n', 'ros__parameters'),
    ('n: {ros__parameters: {model: range_table, ranges: [4, 3, 2, 1]}}\n', 'not a sensor model'),
    ('n: {ros__parameters: {model: magic}}\n', 'not a sensor model'),
    ('n: {ros__parameters: {model: range_table, bogus: 1}}\n', 'not a sensor model'),
    ('n: {ros__parameters: {model: range_table}}\ncalibration: 3\n', 'must be a mapping'),
    ('n: {ros__parameters: {model: range_table}}\ncalibration: {range_scale: .inf}\n',
     'finite number'),
    ('n: {ros__parameters: {model: range_table}}\ncalibration: {range_scale: x}\n',
     'finite number'),
    ('n: {ros__parameters: {model: range_table}}\ncalibration: {range_scale: 0.0}\n',
     'range_scale must be'),
    ('n: {ros__parameters: {model: range_table}}\ncalibration: {range_scale_stddev: -1}\n',
     'range_scale_stddev must be'),
    ('n: {ros__parameters: {model: range_table}}\ncalibration: {rssi_offset_db: 99}\n',
     'rssi_offset_db must be'),
    ('n: {ros__parameters: {model: range_table, angles: [-1.0, 0.0, 1.0]}}\n', 'scan plan'),
    ('n: {ros__parameters: {model: range_table, intensities_db: [3, 6, 9, 12, 15], '
     'ranges: [1, 2, 3, 4, 5]}}\n', 'scan plan'),
])
def test_a_malformed_calibration_is_refused_with_the_reason(tmp_path, text, reason):
    path = _write(tmp_path / 'cal.yaml', text)
    with pytest.raises(ValueError, match=reason):
        load_calibration(path, ScanPlan())
    why = check_params({**VALUES, 'calibration_file': str(path)})
    assert why is not None and why.startswith('calibration_file') and reason in why


def test_an_unreadable_calibration_is_refused(tmp_path):
    why = check_params({**VALUES, 'calibration_file': str(tmp_path / 'missing.yaml')})
    assert why is not None and 'cannot read' in why
    big = _write(tmp_path / 'big.yaml', '#' * (2 << 20))
    with pytest.raises(ValueError, match='too big'):
        load_calibration(big)
    assert check_params({**VALUES, 'calibration_file': ''}) is None


def test_calibrate_fits_the_modules_rssi_offset(tmp_path, capsys):
    # A module reporting 4 dB above the model's reverse link, with its noise, and a few scans
    # 20 dB weaker (reflections): the fitted offset is the module's (the median), the CSV
    # keeps the RSSI, and the localizer takes the offset as fusion.rssi_offset_db.
    from rfid_core.equivalent_models import rssi_model_for
    truth = RangeTableModel(ranges=TRUE_RANGES, p_miss=0.05, p_false=0.02)
    rec = simulate(truth, 2000, 11)
    rng = np.random.default_rng(3)
    reported = rssi_model_for(truth, offset_db=4.0).sample(rec.x, rec.y, rec.codes, rng)
    reported[:40] -= 20.0  # the scans of 40 of the 2000 tags through a reflection
    rec = Recordings(rec.x, rec.y, rec.codes, reported)
    fit = fit_rssi_offset(rec, truth)
    assert fit is not None and fit.offset_db == pytest.approx(4.0, abs=0.3)
    assert fit.n_reads == int((np.isfinite(reported) & rec.codes).sum())
    assert fit_rssi_offset(Recordings(rec.x, rec.y, rec.codes), truth) is None
    write_recordings(tmp_path / 'rec.csv', rec)
    again = read_recordings(tmp_path / 'rec.csv')
    np.testing.assert_array_equal(np.isnan(again.rssi), np.isnan(reported))
    np.testing.assert_allclose(again.rssi[np.isfinite(again.rssi)],
                               reported[np.isfinite(reported)])
    out = tmp_path / 'cal.yaml'
    assert main([str(tmp_path / 'rec.csv'), '--out', str(out)]) == 0
    assert 'RSSI offset: +' in capsys.readouterr().out
    cal = load_calibration(out, ScanPlan())
    assert cal.rssi_offset_db == pytest.approx(4.0, abs=0.5)
    pipeline = build_pipeline({**VALUES, 'calibration_file': str(out)})
    assert pipeline.estimator.belief.config.rssi_offset_db == cal.rssi_offset_db
    # a CSV without RSSI columns still reads, and a bad RSSI is refused with its line
    text = (tmp_path / 'rec.csv').read_text().splitlines()
    bad = text[:2] + [text[2].rsplit(',', 1)[0] + ',loud']
    (tmp_path / 'bad.csv').write_text('\n'.join(bad) + '\n')
    with pytest.raises(ValueError, match='bad.csv:3: RSSI'):
        read_recordings(tmp_path / 'bad.csv')
