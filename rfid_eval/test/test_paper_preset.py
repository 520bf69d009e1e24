"""`--reader paper --mode paper` with the project's defaults: the paper's reader and cost
arrive from the reproduction's starts at every alpha, without touching the tag."""

import pytest

from rfid_core.readers import PAPER
from rfid_core.units import paper_xy_to_base
from rfid_eval.evaluate import Evaluator, Scenario
from rfid_eval.report import OTHER_STARTS_CM

# The collision distance of the Monte Carlo tables (the README's definitions).
COLLISION = 0.05


@pytest.mark.parametrize('alpha', [0.5, 0.7])
@pytest.mark.parametrize('start_cm', [(150.0, 120.0), *OTHER_STARTS_CM[5:9]])
def test_the_paper_preset_arrives_untouched_with_the_defaults(alpha, start_cm):
    r = Evaluator(Scenario(mode='paper', alpha=alpha, reader=PAPER)).run(
        paper_xy_to_base(*start_cm), seed=0)
    assert r.success and r.outcome == 'arrived', (r.outcome, r.windows)
    assert r.final_range < 0.30
    assert r.closest_approach >= COLLISION
