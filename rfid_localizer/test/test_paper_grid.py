"""The grid the paper reader generates (rfid_core.readers 'paper')."""

import math

import pytest

from rfid_core.readers import PAPER, reader_model
from rfid_localizer.codebook import Codebook

RINGS_M = (0.0, 0.10, 0.50, 1.00, 1.50, 2.00, 2.50, 3.00, 3.50, 4.00)


@pytest.fixture(scope='module')
def grid():
    return Codebook.generate(reader_model(PAPER))


def test_cells_ahead_and_their_boundaries(grid):
    ahead = [c for c in grid.cells if abs(c.bearing) <= math.pi / 2]
    assert len(ahead) == 14 and len(grid.cells) == 20
    # extents are the sampled span, half a sample wider: within 1 cm and 0.5 deg of the lines
    for c in grid.cells:
        for r in c.range_extent:
            assert min(abs(r - ring) for ring in RINGS_M) < 0.011
        for b in c.bearing_extent:
            k = math.degrees(b) / 22.5
            assert abs(k - round(k)) * 22.5 < 0.3


def test_innermost_cells_can_say_inside_eps(grid):
    inner = [c for c in grid.cells if c.range_extent[1] < 0.11]
    assert len(inner) == 5
    for c in inner:
        # the planner's arrival rule: range + 0.5 stddev < eps
        assert c.range + 0.5 * c.range_stddev < 0.30
    # every other cell's nominal point is outside eps
    assert all(c.range > 0.30 for c in grid.cells if c not in inner)
