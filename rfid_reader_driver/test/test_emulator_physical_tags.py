"""PhysicalTags: the emulator answering from a physical reader's link budget and geometry."""

import math

import numpy as np
import pytest

from rfid_core.sensor_model import range_table_for_levels
from rfid_reader_driver.emulator import PhysicalTags
from rfid_sim.physical_reader import family

PLAN = range_table_for_levels(8).plan
READER = family('careful', PLAN)(np.random.default_rng(1))
TOP = PLAN.intensities_db[-1]


def _share(pose, power=12.0 + TOP, n=200) -> float:
    tags = PhysicalTags(READER, (1.5, 0.0), 'E200', 12.0, lambda: pose, seed=3)
    heard = [tags(power) for _ in range(n)]
    return sum(bool(h) for h in heard) / n


def test_it_answers_as_the_link_budget_says_for_the_geometry():
    # 1.5 m ahead at the top level: inside its range (2.8 m); at the lowest: outside (0.25 m)
    assert _share((0.0, 0.0, 0.0)) > 0.9
    assert _share((0.0, 0.0, 0.0), power=12.0 + PLAN.intensities_db[0]) < 0.05
    # the antenna turned away (150 deg): the back lobe does not reach it
    assert _share((0.0, 0.0, math.radians(150.0))) < 0.05
    # driven to 0.12 m from it, the lowest level (0.21 m for this reader) hears it
    assert _share((1.38, 0.0, 0.0), power=12.0 + PLAN.intensities_db[0]) > 0.5


def test_rssi_is_whole_dbm_and_unknowns_are_counted():
    tags = PhysicalTags(READER, (1.0, 0.0), 'E200', 12.0, lambda: (0.0, 0.0, 0.0), seed=1)
    (epc, rssi), = tags(12.0 + TOP)
    assert epc == 'E200' and rssi == round(rssi) and -90 < rssi < -20
    assert tags(12.0 + 0.5) == [] and tags.unknown == 1  # not a level of the plan
    lost = PhysicalTags(READER, (1.0, 0.0), 'E200', 12.0, lambda: None)
    assert lost(12.0 + TOP) == [] and lost.unknown == 1
    with pytest.raises(ValueError):
        PhysicalTags(object(), (1.0, 0.0), 'E200', 12.0, lambda: None)
    with pytest.raises(ValueError):
        PhysicalTags(READER, (math.nan, 0.0), 'E200', 12.0, lambda: None)
