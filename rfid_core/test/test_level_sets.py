"""Level sets: the scan plan's power levels and their read ranges from one rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.equivalent_models import nominal_read_ranges
from rfid_core.sensor_model import (
    level_intensities,
    level_set,
    LOWEST_RANGE,
    range_table_for_levels,
    read_range_for,
)


def test_four_levels_are_the_papers():
    assert level_set(4) == ((3.0, 6.0, 9.0, 12.0), (1.0, 2.0, 3.0, 4.0))


@pytest.mark.parametrize('n', [5, 6, 7, 8, 12])
def test_more_levels_add_shorter_ranges_below_the_papers(n):
    intensities, ranges = level_set(n)
    assert len(intensities) == len(ranges) == n
    assert intensities[-4:] == (3.0, 6.0, 9.0, 12.0) and ranges[-4:] == (1.0, 2.0, 3.0, 4.0)
    assert np.all(np.diff(intensities) > 0)
    assert np.all(np.diff(ranges) > 0)
    # the lowest level reads inside eps (0.30 m) even for a reader reaching 20 % further
    assert ranges[0] == pytest.approx(LOWEST_RANGE, abs=1e-3) and ranges[0] * 1.2 <= 0.30 + 1e-3
    # evenly spaced in dB below the paper's levels, in the M100's 0.01 dB steps
    below = np.diff(intensities[:n - 3])
    assert np.allclose(below, below[0], atol=0.011)
    assert all(abs(i * 100 - round(i * 100)) < 1e-9 for i in intensities)


def test_six_and_eight_levels():
    assert level_intensities(6) == (-9.04, -3.02, 3.0, 6.0, 9.0, 12.0)
    assert level_intensities(8) == (-9.04, -6.03, -3.02, -0.01, 3.0, 6.0, 9.0, 12.0)


def test_below_the_paper_the_range_falls_20_db_per_decade():
    assert read_range_for(3.0 - 20.0) == pytest.approx(0.1)
    assert read_range_for(3.0 - 6.0206) == pytest.approx(0.5, rel=1e-4)
    # the paper's table in between and its last slope beyond 12 dB
    assert read_range_for(4.5) == pytest.approx(1.5)
    assert read_range_for(15.0) == pytest.approx(5.0)


@pytest.mark.parametrize('bad', [3, 0, -1, 17, 4.0, True, '6'])
def test_bad_level_counts_are_refused(bad):
    with pytest.raises(ValueError, match='levels'):
        level_set(bad)


@pytest.mark.parametrize('bad', [0.0, 1.0, 2.0, math.nan])
def test_bad_lowest_ranges_are_refused(bad):
    with pytest.raises(ValueError, match='lowest_range'):
        level_set(6, bad)


def test_the_range_table_of_a_level_set():
    model = range_table_for_levels(6, p_miss=0.05)
    assert model.plan.intensities_db == level_set(6)[0]
    assert model.ranges == level_set(6)[1] and model.p_miss == 0.05
    assert nominal_read_ranges(model)[:, 1] == pytest.approx(level_set(6)[1])
    # a tag 0.2 m straight ahead is read at the lowest level, one 0.3 m away is not
    assert model.expected_code(np.array(0.2), np.array(0.0))[0, 1]
    assert not model.expected_code(np.array(0.3), np.array(0.0))[0, 1]
