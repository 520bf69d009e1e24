import json
import math

import pytest

from wmr_sim.evaluate import Evaluator, main, random_targets, Scenario, summarize


def test_same_seed_same_result():
    s = Scenario(p_miss=0.05, distance_noise=0.05, heading_noise=0.05)
    a = Evaluator(s).run((1.2, -1.5), seed=7)
    b = Evaluator(s).run((1.2, -1.5), seed=7)
    assert a == b


def test_the_paper_case_arrives_without_touching_the_tag():
    r = Evaluator(Scenario()).run((1.2, -1.5))
    assert r.success and r.outcome == 'arrived'
    assert r.final_range < 0.30 and r.closest_approach > 0.05
    assert r.windows == len(r.log) and r.travel_time == pytest.approx(10.0 * r.windows)
    # The first window aims at the first estimate, as the paper's planner does.
    assert r.log[0].heading == pytest.approx(r.log[0].est_bearing)


@pytest.mark.parametrize('target', [(1.2, -1.5), (0.5, -1.5)])
def test_robust_mode_arrives_from_the_paper_cases(target):
    r = Evaluator(Scenario(mode='robust')).run(target)
    assert r.success, (r.outcome, r.windows, r.final_range)


def test_a_tag_out_of_reach_is_reported_not_found():
    r = Evaluator(Scenario(max_windows=60)).run((-8.0, 0.0))
    assert not r.success and r.outcome == 'tag not found'


def test_random_targets_lie_in_the_field():
    targets = random_targets(200, seed=1)
    assert len(targets) == 200
    for x, y in targets:
        assert 0.5 - 1e-9 <= math.hypot(x, y) <= 4.0 + 1e-9
        assert x >= -1e-9
    assert random_targets(200, seed=1) == targets
    assert random_targets(200, seed=2) != targets


def test_summary_and_json_output(tmp_path, capsys):
    out = tmp_path / 'runs.json'
    assert main(['--random', '3', '--seed', '4', '--json', str(out), '--quiet']) == 0
    data = json.loads(out.read_text())
    assert data['summary']['runs'] == 3 and len(data['runs']) == 3
    assert 0.0 <= data['summary']['success_rate'] <= 1.0
    printed = json.loads(capsys.readouterr().out)
    assert printed == data['summary']
    assert summarize([])['runs'] == 0
