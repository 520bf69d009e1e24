import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rfid_core.equivalent_models import nominal_read_ranges
from rfid_eval.batch import batch_client
from rfid_eval.evaluate import (
    Evaluator,
    nominal_model,
    random_targets,
    RunResult,
    Scenario,
    summarize,
    wilson_interval,
)
from rfid_eval.montecarlo import (
    benchmark_jobs,
    markdown_table,
    plot_success_vs_time,
    Preset,
    PRESETS,
    run_benchmark,
    STRATEGIES,
    Strategy,
    strategy_by_name,
)
from rfid_sim.truth_readers import Realistic, TruthReader

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def client():
    """A LocalCluster of 2 workers, shared by this module's tests (it takes seconds to start)."""
    with batch_client(workers=2) as c:
        yield c


def _result(success, windows, closest, outcome='arrived', path=1.0, final=0.1):
    return RunResult((1.0, 0.0), 0, outcome=outcome, success=success, windows=windows,
                     travel_time=10.0 * windows, path_length=path, closest_approach=closest,
                     final_range=final)


def test_summarise_hand_made_results():
    rs = [_result(True, 2, 0.20, path=1.0), _result(True, 4, 0.10, path=2.0),
          _result(False, 30, 0.01, 'max windows', path=5.0),
          _result(False, 8, 0.04, 'arrived', path=3.0),              # touched the tag
          _result(False, 5, 0.50, 'arrived', path=2.5, final=0.4)]   # stopped outside eps
    s = summarize(rs, collision=0.05, eps=0.30)
    assert s['runs'] == 5 and s['successes'] == 2 and s['success_rate'] == 0.4
    assert s['windows_mean'] == pytest.approx(9.8) and s['windows_median'] == 5.0
    assert s['windows_p95'] == pytest.approx(8 + 0.8 * 22)
    assert s['time_mean'] == pytest.approx(98.0) and s['time_median'] == 50.0
    assert s['path_mean'] == pytest.approx(2.7) and s['path_median'] == 2.5
    assert s['closest_min'] == 0.01 and s['closest_median'] == pytest.approx(0.10)
    assert s['collisions'] == 2 and s['false_arrivals'] == 1
    assert s['outcomes'] == {'arrived': 4, 'max windows': 1}
    lo, hi = s['success_ci95']
    assert lo < 0.4 < hi
    empty = summarize([], collision=0.05)
    assert empty['runs'] == 0 and math.isnan(empty['success_rate'])
    assert math.isnan(empty['windows_mean']) and empty['collisions'] == 0


def test_wilson_interval():
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-3)
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.7225, abs=1e-3)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_strategies_and_presets():
    names = [s.name for s in STRATEGIES]
    assert len(set(names)) == len(names)
    for a in (0.3, 0.5, 0.7):
        for m in ('grid', 'fused'):
            sc = strategy_by_name(f'paper a={a} {m}').scenario(PRESETS['benchmark'])
            assert (sc.mode, sc.alpha, sc.method) == ('paper', a, m)
    assert strategy_by_name('naive fused').scenario(PRESETS['noise-free']).mode == 'naive'
    assert strategy_by_name('robust fused').scenario(PRESETS['noise-free']).mode == 'robust'
    bench = strategy_by_name('robust fused').scenario(PRESETS['benchmark'])
    assert (bench.p_miss, bench.mismatch, bench.distance_noise, bench.heading_noise) == \
        (0.05, 0.10, 0.05, 0.05)
    assert strategy_by_name('robust fused').scenario(PRESETS['noise-free']) == \
        Scenario(mode='robust', method='fused', rssi=False, belief_p_false=None)
    with pytest.raises(ValueError, match='unknown Scenario field'):
        Strategy('bad', {'alfa': 0.3}).scenario(PRESETS['noise-free'])
    with pytest.raises(ValueError, match='unknown strategy'):
        strategy_by_name('nope')


def test_pool_and_serial_give_the_same_results(client):
    preset = Preset('t', p_miss=0.05, mismatch=0.1, distance_noise=0.05, heading_noise=0.05,
                    seed=5, max_windows=8)
    strategies = [strategy_by_name('paper a=0.7 fused'), strategy_by_name('naive fused')]
    seen = []
    serial = run_benchmark(preset, strategies, 3, workers=1,
                           progress=lambda i, n: seen.append((i, n)))
    pooled = run_benchmark(preset, strategies, 3, client=client)
    assert serial == pooled
    assert seen[-1] == (6, 6)
    jobs = benchmark_jobs(preset, strategies, 3)
    assert [(j.label, j.seed) for j in jobs] == [(s.name, 5 + i) for s in strategies
                                                 for i in range(3)]
    targets = random_targets(3, 5)
    for rs in serial.values():
        assert [r.target for r in rs] == targets
        assert [r.seed for r in rs] == [5, 6, 7]
    with pytest.raises(ValueError):
        run_benchmark(preset, strategies, 0)


def test_table_plot_and_script(tmp_path, capsys):
    s = summarize([_result(True, 2, 0.2), _result(False, 30, 0.01, 'max windows')], 0.05)
    table = markdown_table({'a': s, 'b': s})
    assert table.count('\n') == 3 and '| a | 50.0 % |' in table
    assert table.endswith('| 1 | 0 |')
    plot_success_vs_time({'a': s}, str(tmp_path / 'p.png'))
    assert (tmp_path / 'p.png').read_bytes()[:4] == b'\x89PNG'
    spec = importlib.util.spec_from_file_location('bench_mc', ROOT / 'scripts' /
                                                  'bench_montecarlo.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / 'bench'
    assert mod.main(['--runs', '2', '--workers', '1', '--preset', 'noise-free',
                     '--strategy', 'naive fused', '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    assert '| naive fused |' in printed
    assert '| naive fused |' in (out / 'MONTECARLO.md').read_text()
    data = json.loads((out / 'montecarlo.json').read_text())
    assert data['summaries']['naive fused']['runs'] == 2
    assert len(data['runs']['naive fused']) == 2
    assert (out / 'success_vs_time.png').exists()


def test_learning_sequences_carry_the_offset_from_one_approach_to_the_next(capsys):
    from rfid_eval.montecarlo import LEARN_RSSI_OFFSET, learning_sequences
    preset = PRESETS['benchmark']
    learning = Strategy('learnt', {'rssi_offset_db': -6.0, **LEARN_RSSI_OFFSET})
    seqs = learning_sequences(preset, learning, 2, 3)
    assert [len(s) for s in seqs] == [3, 3]
    # the runs of a Monte Carlo of as many runs: its tags and seeds, in order
    assert [r.seed for s in seqs for r in s] == [preset.seed + i for i in range(6)]
    assert [r.target for s in seqs for r in s] == random_targets(6, preset.seed)
    # the first approach of a sequence is a fresh run; the next ones start from what the
    # last one learnt, which heads for the module's -6 dB and narrows
    fresh = run_benchmark(preset, [learning], 6, workers=1)['learnt']

    def windows(r):  # a Monte Carlo run keeps no log
        return r.windows, r.final_pose, r.rssi_offset
    assert windows(seqs[0][0]) == windows(fresh[0]) and windows(seqs[1][0]) == windows(fresh[3])
    assert windows(seqs[0][1]) != windows(fresh[1])
    for s in seqs:
        means = [r.rssi_offset[0] for r in s]
        sds = [r.rssi_offset[1] for r in s]
        assert means[-1] < -3.0 and sds[-1] < sds[0] < 6.0
    assert [[windows(r) for r in s] for s in learning_sequences(
        preset, learning, 2, 3, workers=2)] == [[windows(r) for r in s] for s in seqs]
    with pytest.raises(ValueError, match='does not learn'):
        learning_sequences(preset, Strategy('x', {}), 1, 1)
    spec = importlib.util.spec_from_file_location('bench_rl', ROOT / 'scripts' /
                                                  'bench_rssi_learning.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(['--preset', 'noise-free', '--sequences', '2', '--length', '2',
                     '--workers', '1']) == 0
    printed = capsys.readouterr().out
    assert '| 2 | ' in printed and '| offset learnt, kept across approaches |' in printed
    assert '| offset taken as 0 |' in printed


def test_truth_presets():
    assert PRESETS['realistic'].truth == 'realistic'
    assert PRESETS['benchmark'].truth == PRESETS['noise-free'].truth == 'nominal'
    active = strategy_by_name('active fused')
    nominal = nominal_read_ranges(nominal_model(active.scenario(PRESETS['noise-free'])))
    for name, scale in (('short20', 0.8), ('long20', 1.2)):
        sc = active.scenario(PRESETS[name])
        assert sc.mismatch == pytest.approx(scale - 1.0) and sc.p_miss == 0.05
        np.testing.assert_allclose(nominal_read_ranges(Evaluator(sc).truth_of(0)),
                                   scale * nominal)
    realistic = Evaluator(active.scenario(PRESETS['realistic']))
    a, b = realistic.truth_of(1), realistic.truth_of(2)
    assert isinstance(a, TruthReader) and not np.array_equal(a.scales, b.scales)


def test_per_run_truths_do_not_depend_on_the_pool(client):
    """A spec drawn per run (the preset) and a factory object (a strategy's field) give the
    same runs in one process and in a pool; the factory reaches the workers pickled."""
    preset = Preset('t', p_miss=0.05, distance_noise=0.05, heading_noise=0.05, seed=3,
                    max_windows=6, truth='per-tag:3')
    factory = Realistic(nominal_model(Scenario(), p_miss=0.05))  # the default plan's reader
    strategies = [Strategy('spec', {'mode': 'active'}),
                  Strategy('factory', {'mode': 'active', 'truth': factory})]
    serial = run_benchmark(preset, strategies, 3, workers=1)
    pooled = run_benchmark(preset, strategies, 3, client=client)
    assert serial == pooled
    assert serial['spec'] != serial['factory']
    with pytest.raises(ValueError, match='unknown truth term'):
        run_benchmark(Preset('bad', truth='nope'), strategies[:1], 1)
