"""The codebook (grid method) of plans with more power levels."""

from __future__ import annotations

import numpy as np
import pytest

from rfid_core.sensor_model import level_set, range_table_for_levels, RangeTableModel, ScanPlan
from rfid_localizer.codebook import Codebook
from rfid_localizer.estimators import make_estimator


@pytest.mark.parametrize('n', [6, 8])
def test_more_levels_make_more_cells_and_small_ones_near_the_robot(n):
    four = Codebook.generate(RangeTableModel(), dr=0.02)
    book = Codebook.generate(range_table_for_levels(n), dr=0.02)
    assert len(book.cells) > len(four.cells)
    # a tag 0.2 m straight ahead decodes to a cell inside the 0.25 m read range
    code = range_table_for_levels(n).expected_code(np.array(0.2), np.array(0.0))
    cell = book.decode(code).cell
    assert cell is not None and cell.range_extent[1] <= level_set(n)[1][0] + 0.02
    # where the paper's plan only knows "inside 1 m"
    assert four.decode(RangeTableModel().expected_code(np.array(0.2), np.array(0.0))
                       ).cell.range_extent[1] >= 0.99


def test_the_grid_estimator_of_six_levels():
    model = range_table_for_levels(6)
    est = make_estimator('grid', model, Codebook.generate(model, dr=0.02))
    e = est.update(model.expected_code(np.array(0.4), np.array(0.1)), None)
    assert e.found and 0.25 <= e.range <= 0.5


def test_a_plan_of_too_many_reads_is_refused():
    plan = ScanPlan(level_set(16)[0], tuple(np.linspace(-1.5, 1.5, 4)))
    with pytest.raises(ValueError, match='62 reads'):
        Codebook.generate(RangeTableModel(plan, ranges=level_set(16)[1]), dr=0.1)
