"""The closed loop on a reader that is not the belief reaches the tag without touching it;
the coverage of the range stddev near the tag.

The reader is the ``physical-careful`` preset's (rfid_core.physical_reader: a patch antenna,
ranges that follow the module's power, Rician fades): on these three of its tags the shipped
planner without its guard drives into the tag; with it, it arrives short of it.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from rfid_eval.evaluate import Evaluator, near_coverage, RunResult, summarize
from rfid_eval.montecarlo import PRESETS, random_targets, strategy_by_name
from rfid_eval.run_record import WindowRecord

PRESET = PRESETS['physical-careful']
# The robot's localizer (robot.yaml: RSSI on, the module's offset learnt from 0 +- 6 dB).
SCENARIO = strategy_by_name('default, offset learnt').scenario(PRESET)
RUNS = (12, 17, 27)


@pytest.mark.parametrize('i', RUNS)
def test_the_guard_reaches_the_tag_without_touching_it(i):
    target = random_targets(30, PRESET.seed)[i]  # the tags of a 30-run benchmark
    seed = PRESET.seed + i
    guarded = Evaluator(SCENARIO).run(target, seed)
    assert guarded.success, (guarded.outcome, guarded.final_range)
    assert guarded.closest_approach >= SCENARIO.collision
    unguarded = Evaluator(replace(SCENARIO, guard_factor=0.0)).run(target, seed)
    assert unguarded.closest_approach < SCENARIO.collision


def test_the_coverage_of_the_range_stddev_near_the_tag():
    def w(err, sd):
        return WindowRecord(0, 0.0, 0, 1.0 + err, 0.0, sd, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0,
                            (0.0, 0.0, 0.0))

    # Only each run's last two windows count: the first window's error of 5 stddevs is out.
    runs = [RunResult((1.0, 0.0), 0, log=[w(0.5, 0.1), w(0.05, 0.1), w(0.15, 0.1)]),
            RunResult((1.0, 0.0), 1, log=[w(-0.3, 0.1), w(0.0, 0.1)])]
    assert near_coverage(runs) == (0.5, 0.75, 4)
    s = summarize(runs)
    assert (s['coverage_1sigma'], s['coverage_2sigma'], s['coverage_estimates']) == (
        0.5, 0.75, 4)
    assert near_coverage([RunResult((1.0, 0.0), 0)])[2] == 0
