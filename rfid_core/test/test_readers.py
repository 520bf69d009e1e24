import math

import numpy as np
import pytest

from rfid_core.readers import DEFAULT, PAPER, reader_model, READERS
from rfid_core.sensor_model import model_from_params, RangeTableModel

RINGS_M = (0.10, 0.50, 1.00, 1.50, 2.00, 2.50, 3.00, 3.50, 4.00)


def test_presets_by_name():
    assert READERS == (DEFAULT, PAPER)
    assert reader_model().to_params() == RangeTableModel().to_params()
    assert reader_model(DEFAULT, p_miss=0.05).p_miss == 0.05
    with pytest.raises(ValueError, match='reader must be one of'):
        reader_model('papers')
    assert reader_model(PAPER).ranges[0] == pytest.approx(0.10)
    assert reader_model().ranges[0] == pytest.approx(1.0)


def test_paper_reader_gives_table_1_straight_ahead_inside_its_innermost_range():
    m = reader_model(PAPER)
    table1 = np.array([[False, True, False], [True] * 3, [True] * 3, [True] * 3])
    for r in (0.02, 0.05, 0.095):
        assert np.array_equal(m.expected_code(np.array([r]), np.array([0.0]))[0], table1)
    # beyond 10 cm the 3 dB reads are silent; the default reader never gives the code
    beyond = m.expected_code(np.array([0.3]), np.array([0.0]))[0]
    assert not beyond[0].any() and beyond[1:].all()
    default = reader_model(DEFAULT)
    rs = np.linspace(0.01, 4.5, 300)
    codes = default.expected_code(rs, np.zeros_like(rs))
    assert not any(np.array_equal(c, table1) for c in codes)


def test_paper_reader_boundaries_lie_on_the_figure_and_per_intensity_beams():
    m = reader_model(PAPER)
    assert all(any(math.isclose(r, ring) for ring in RINGS_M) for r in m.ranges)
    for h in m.beam_half_widths:
        k = math.degrees(h) / 22.5
        assert k == pytest.approx(round(k))
    assert m.beam_half_widths[0] < math.pi / 4 < m.beam_half_widths[1]


def test_per_intensity_beam_half_widths():
    narrow_low = RangeTableModel(beam_half_width=(0.3, 0.8, 0.8, 0.8))
    assert narrow_low.beam_half_width == pytest.approx(0.8)
    assert narrow_low.beam_half_widths == (0.3, 0.8, 0.8, 0.8)
    # a tag 0.5 rad off the -pi/4 beam, in range of every level: seen except at 3 dB
    b = -math.pi / 4 + 0.5
    code = narrow_low.expected_code(np.array([0.5 * math.cos(b)]), np.array([0.5 * math.sin(b)]))
    assert code[0][:, 0].tolist() == [False, True, True, True]
    # one value per level equals the scalar form, also with soft edges
    same = RangeTableModel(beam_half_width=(0.6,) * 4, edge_width=0.1)
    scalar = RangeTableModel(beam_half_width=0.6, edge_width=0.1)
    x, y = np.array([0.5, 1.5, -0.2]), np.array([0.3, -1.0, 0.1])
    assert np.allclose(same.p_found(x, y), scalar.p_found(x, y))
    assert same.to_params()['beam_half_width'] == pytest.approx(0.6)
    # the per-level form round-trips through the flat parameters
    again = model_from_params(narrow_low.to_params())
    assert again.beam_half_widths == narrow_low.beam_half_widths
    for bad in ((0.3, 0.8, 0.8), (0.8, 0.3, 0.8, 0.8), (0.3, 0.8, 0.8, 4.0), (0.3, 'x', 1, 1),
                (0.3, math.nan, 1.0, 1.0)):
        with pytest.raises(ValueError, match='beam_half_width'):
            RangeTableModel(beam_half_width=bad)
