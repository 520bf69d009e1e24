"""plot_run draws a run from an evaluator JSON or a bag, and extracts the right data."""

from __future__ import annotations

from dataclasses import asdict
import json
import math

import pytest
from test_bag import write_run_bag

from rfid_core.bag import make_typestore
from rfid_core.run_data import MOVE, read_run, STOP
from rfid_eval.evaluate import Evaluator, Scenario
from rfid_eval.plot_tool import main, record_from_bag, record_from_evaluator, run_summary

PNG = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def evaluator_json(tmp_path_factory):
    scenario = Scenario()
    ev = Evaluator(scenario)
    runs = [ev.run((1.2, -1.5)), ev.run((2.0, 0.5), seed=1)]
    path = tmp_path_factory.mktemp('eval') / 'runs.json'
    path.write_text(json.dumps({'scenario': asdict(scenario), 'summary': {},
                                'runs': [asdict(r) for r in runs]}))
    return path, runs


def test_evaluator_run_becomes_a_record(evaluator_json):
    path, runs = evaluator_json
    doc = json.loads(path.read_text())
    for i, run in enumerate(runs):
        rec = record_from_evaluator(doc, i)
        assert len(rec.windows) == run.windows == len(run.log)
        assert rec.target == run.target
        assert rec.final_true_range == pytest.approx(run.final_range)
        assert rec.success == run.success  # the record judges as the evaluator did
        assert rec.path[0][1:] == pytest.approx(run.log[0].pose[:2])
        assert rec.path[-1][1:] == pytest.approx(run.final_pose[:2])
        assert rec.final_pose == pytest.approx(run.final_pose)
        assert [w.est_range for w in rec.windows] == [w.est_range for w in run.log]
        assert [(w.next_heading, w.next_distance) for w in rec.windows] == [
            (w.next_heading, w.next_distance) for w in run.log]
    with pytest.raises(IndexError):
        record_from_evaluator(doc, 5)
    with pytest.raises(ValueError):
        record_from_evaluator({'runs': []})
    with pytest.raises(ValueError):
        record_from_evaluator({'runs': [{'target': [1.0, 2.0], 'log': [{'window': 1}]}]})


def test_cli_plots_an_evaluator_run(evaluator_json, tmp_path, capsys):
    path, runs = evaluator_json
    out = tmp_path / 'sub' / 'eval.png'
    assert main([str(path), '--run', '1', '-o', str(out)]) == 0
    assert out.read_bytes()[:8] == PNG and out.stat().st_size > 10_000
    text = capsys.readouterr().out
    assert f'in {runs[1].windows} windows' in text and str(out) in text
    assert main([str(path), '--run', '9', '-o', str(out)]) == 2
    assert 'out of range' in capsys.readouterr().err


def test_bag_run_becomes_a_record(tmp_path):
    data = read_run(write_run_bag(tmp_path / 'bag', make_typestore()))
    rec = record_from_bag(data)
    assert len(rec.windows) == 2 and rec.outcome == 'arrived' and rec.reason == ''
    w1, w2 = rec.windows
    assert (w1.heading, w1.distance, w2.heading, w2.distance) == (-0.9, 0.8, -0.1, 0.9)
    assert w1.est_range == pytest.approx(math.hypot(1.2, 1.5))
    assert w1.true_range == pytest.approx(math.hypot(1.2, 1.5))
    assert w1.next_distance == pytest.approx(0.4)
    assert w1.time == 0.0 and w2.time == pytest.approx(10.0)
    assert w2.pose[:2] == pytest.approx((0.8 * math.cos(-0.9), 0.8 * math.sin(-0.9)))
    stop = next(c for c in data.commands if c.mode == STOP)
    assert len(rec.path) == 3 and rec.elapsed == pytest.approx(stop.t - data.moves[0].t)
    assert rec.final_true_range < 0.30 and rec.success
    last = data.truth_at(stop.t)
    assert rec.final_pose == (last.x, last.y, last.yaw)
    summary = run_summary(rec, tmp_path / 'p.png', tmp_path / 'bag')
    # The time to the tag counts from the start of the scan the first window was planned from.
    first = next(e for e in data.estimates if e.scan_id == data.moves[0].scan_id)
    assert first.scan_start < data.moves[0].t
    assert rec.time_to_tag() == pytest.approx(stop.t - first.scan_start)
    assert f'reached the tag in 2 windows and {stop.t - first.scan_start:.1f} s' in summary
    assert 'inside the stop radius of 0.30 m' in summary and 'p.png' in summary
    rec = record_from_bag(data, target=(5.0, 5.0), eps=0.1)
    assert rec.target == (5.0, 5.0) and not rec.success
    assert 'did not reach the tag' in run_summary(rec)


def test_cli_plots_a_bag(tmp_path, capsys):
    bag = write_run_bag(tmp_path / 'bag', make_typestore())
    out = tmp_path / 'bag.png'
    assert main([str(bag), '-o', str(out)]) == 0
    assert out.read_bytes()[:8] == PNG and out.stat().st_size > 10_000
    assert 'in 2 windows' in capsys.readouterr().out


def test_a_bag_without_the_tag_needs_a_target(tmp_path, capsys):
    bag = write_run_bag(tmp_path / 'bag', make_typestore(), metadata=False)
    out = tmp_path / 'x.png'
    assert main([str(bag), '-o', str(out)]) == 2
    assert '--target' in capsys.readouterr().err and not out.exists()
    assert main([str(bag), '-o', str(out), '--target', '1.2', '-1.5']) == 0
    assert out.exists()
    with pytest.raises(SystemExit):
        main([str(bag), '--eps', 'nan'])


def test_an_unfinished_recording_says_so(tmp_path):
    data = read_run(write_run_bag(tmp_path / 'bag', make_typestore()))
    data.commands = [c for c in data.commands if c.mode == MOVE]
    rec = record_from_bag(data)
    assert rec.outcome == 'unfinished' and not rec.success
    assert all(math.isnan(v) for v in rec.final_pose)
