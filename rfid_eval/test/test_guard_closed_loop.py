"""The closed loop on a reader that is not the belief: it reaches the tag without touching it.

The reader is the ``physical-careful`` preset's (rfid_sim.physical_reader: a patch antenna,
ranges that follow the module's power, Rician fades): on these three of its tags the shipped
planner without its guard drives into the tag; with it, it arrives short of it.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from rfid_eval.evaluate import Evaluator
from rfid_eval.montecarlo import PRESETS, random_targets, strategy_by_name

PRESET = PRESETS['physical-careful']
# The robot's localizer (robot.yaml: RSSI on, the module's offset learnt from 0 +- 6 dB).
SCENARIO = strategy_by_name('default, offset learnt').scenario(PRESET)
RUNS = (14, 17, 28)


@pytest.mark.parametrize('i', RUNS)
def test_the_guard_reaches_the_tag_without_touching_it(i):
    target = random_targets(30, PRESET.seed)[i]  # the tags of a 30-run benchmark
    seed = PRESET.seed + i
    guarded = Evaluator(SCENARIO).run(target, seed)
    assert guarded.success, (guarded.outcome, guarded.final_range)
    assert guarded.closest_approach >= SCENARIO.collision
    unguarded = Evaluator(replace(SCENARIO, guard_factor=0.0)).run(target, seed)
    assert unguarded.closest_approach < SCENARIO.collision

