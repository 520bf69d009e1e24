"""The closed loop on each physical preset reaches the tag without touching it.

Readers written from the link budget (rfid_sim.physical_reader), the robot's localizer
(robot.yaml: RSSI on, the module's offset learnt from 0 +- 6 dB), through the headless
evaluator. The tags are of the presets' 100-tag benchmark (``scripts/bench_physical.py``):
on the typical and cluttered ones the guard of a single scan (no memory of the looks, no
slow-down, arrival on a learnt scale) drove into the tag; a careful site's are tags the
unguarded planner drives into (test_guard_closed_loop.py).
"""

from __future__ import annotations

import pytest

from rfid_eval.evaluate import Evaluator
from rfid_eval.montecarlo import PRESETS, random_targets, strategy_by_name

RUNS = 100
CASES = {
    'physical-careful': (0, 2),
    'physical-typical': (34, 71),
    'physical-cluttered': (31, 75),
}


@pytest.mark.parametrize('preset, i', [(p, i) for p, tags in CASES.items() for i in tags])
def test_the_closed_loop_reaches_the_tag_without_touching_it(preset, i):
    p = PRESETS[preset]
    scenario = strategy_by_name('default, offset learnt').scenario(p)
    target = random_targets(RUNS, p.seed)[i]
    result = Evaluator(scenario).run(target, p.seed + i)
    assert result.closest_approach >= scenario.collision, result.closest_approach
    assert result.success, (result.outcome, result.final_range)
