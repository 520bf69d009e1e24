from __future__ import annotations

import math

import numpy as np
import pytest

from rfid_core.sensor_model import LinkBudgetModel, RangeTableModel
from rfid_localizer.codebook import Codebook


@pytest.fixture(scope='module')
def model():
    return RangeTableModel()


@pytest.fixture(scope='module')
def book(model):
    return Codebook.generate(model, dr=0.02, dbearing=math.radians(1.0))


def test_default_model_cells_partition_the_workspace(model, book):
    # four rings (one per read range) times four sectors (where the three beams overlap)
    assert len(book.cells) == 16
    total = sum(c.frequency for c in book.cells) + book.not_found_frequency
    assert total == pytest.approx(1.0)
    # the readable region is the front half disc of the longest range
    r_max = model.max_range * 1.1
    seen = sum(c.area for c in book.cells)
    assert seen == pytest.approx(0.5 * math.pi * 4.0 ** 2, rel=0.01)
    assert book.not_found_frequency == pytest.approx(1.0 - seen / (math.pi * r_max ** 2),
                                                     abs=1e-6)
    assert len({c.code for c in book.cells}) == len(book.cells)
    assert book.not_found_code not in {c.code for c in book.cells}


def test_nominal_points_lie_in_their_cell_and_decode_to_it(model, book):
    for cell in book.cells:
        code = model.expected_code(np.array(cell.x), np.array(cell.y))
        assert book.plan.flatten(code) == cell.code
        d = book.decode(code)
        assert d.found and d.exact and d.cell is cell
        assert book.decode(np.array(cell.code)).cell is cell
        lo, hi = cell.range_extent
        assert lo <= cell.range <= hi
        assert cell.bearing_extent[0] <= cell.bearing <= cell.bearing_extent[1]
        assert math.hypot(cell.x, cell.y) == pytest.approx(cell.range)
        assert cell.range_stddev > 0 and cell.bearing_stddev > 0


@pytest.mark.parametrize('dr, dbearing', [(0.02, math.radians(1.0)),
                                           (0.005, math.radians(0.25))])
def test_cell_spread_matches_an_annular_sector(model, dr, dbearing):
    book = Codebook.generate(model, dr=dr, dbearing=dbearing)
    # The innermost cell seen by the right and the middle beam: the sector of radius the
    # first read range between the middle beam's right edge and the right beam's left edge.
    radius = model.ranges[0]
    lo = model.plan.angles[1] - model.beam_half_width
    hi = model.plan.angles[0] + model.beam_half_width
    cell = next(c for c in book.cells if c.range_extent[1] < 1.1 * radius
                and lo < c.bearing < hi)
    assert cell.range_extent == pytest.approx((0.0, radius), abs=dr)
    assert cell.bearing_extent == pytest.approx((lo, hi), abs=dbearing)
    half = (hi - lo) / 2.0
    assert cell.area == pytest.approx(half * radius ** 2, rel=0.01)
    # The nominal point is the sample nearest the area-weighted centroid of the sector, which
    # lies on its bisector at 2 R sin(a) / (3 a) from the apex (a: the half-angle), so within
    # half a sample diagonal of it. (2 R / 3, the centroid of a triangle, is farther off.)
    centroid = 2.0 * radius * math.sin(half) / (3.0 * half)
    diagonal = math.hypot(dr, centroid * dbearing)
    assert abs(cell.range - centroid) <= 0.5 * diagonal
    assert abs(2.0 * radius / 3.0 - centroid) > 0.5 * diagonal
    assert cell.bearing == pytest.approx((lo + hi) / 2.0, abs=dbearing)
    # bearings uniform over the wedge: the stddev of a uniform width 2 a about its middle
    assert cell.bearing_stddev == pytest.approx(2.0 * half / math.sqrt(12.0), abs=dbearing)


def test_random_positions_decode_to_a_cell_containing_them(model, book):
    rng = np.random.default_rng(3)
    r = rng.uniform(0.05, 3.95, 200)
    b = rng.uniform(-1.5, 1.5, 200)
    x, y = r * np.cos(b), r * np.sin(b)
    codes = model.expected_code(x, y)
    for xi, yi, code in zip(x, y, codes, strict=False):
        d = book.decode(code)
        assert d.found and d.exact
        rlo, rhi = d.cell.range_extent
        assert rlo - 0.02 <= math.hypot(xi, yi) <= rhi + 0.02


def test_impossible_codes_decode_to_a_plausible_cell(model, book):
    # seen at 3 dB on the middle beam but missed at 12 dB there: one miss away from
    # the innermost front cells
    code = np.zeros((4, 3), dtype=bool)
    code[:, 0:2] = True
    code[3, 1] = False
    d = book.decode(code)
    assert d.found and not d.exact
    assert d.cell.code == book.plan.flatten(np.array([[1, 1, 0]] * 4, dtype=bool))
    # every single-bit corruption of a cell's code decodes to some cell, never raises
    for cell in book.cells:
        for k in range(12):
            bits = list(cell.code)
            bits[k] = not bits[k]
            d = book.decode(bits)
            if any(bits):
                assert d.found and d.cell is not None
                if tuple(bits) not in {c.code for c in book.cells}:
                    assert not d.exact
                    hamming = sum(a != b for a, b in zip(d.cell.code, bits, strict=False))
                    assert hamming == 1


def test_all_false_is_not_found_and_bad_shapes_refused(book):
    d = book.decode(np.zeros((4, 3), dtype=bool))
    assert not d.found and d.cell is None
    with pytest.raises(ValueError):
        book.decode(np.zeros((3, 4)))
    with pytest.raises(ValueError):
        book.decode([1, 0, 2] * 4)


def test_yaml_round_trip(tmp_path, book):
    path = tmp_path / 'cb.yaml'
    book.to_yaml(path)
    again = Codebook.from_yaml(path)
    assert again.cells == book.cells
    assert again.plan == book.plan
    assert again.not_found_frequency == book.not_found_frequency
    code = np.array(book.cells[5].code)
    assert again.decode(code) == book.decode(code)
    (tmp_path / 'bad.yaml').write_text('format: something_else\n')
    with pytest.raises(ValueError):
        Codebook.from_yaml(tmp_path / 'bad.yaml')
    text = path.read_text().replace("code: '", "code: '2", 1)
    (tmp_path / 'bad2.yaml').write_text(text)
    with pytest.raises(ValueError):
        Codebook.from_yaml(tmp_path / 'bad2.yaml')


def test_link_budget_codebook_contains_table_1():
    m = LinkBudgetModel()
    book = Codebook.generate(m, dr=0.02, dbearing=math.radians(1.0))
    table_1 = np.array([[0, 1, 0], [1, 1, 1], [1, 1, 1], [1, 1, 1]], dtype=bool)
    cell = book.cell_for_code(table_1)
    assert cell is not None
    assert abs(cell.bearing) < 0.2 and 0.6 < cell.range < 1.3
    assert sum(c.frequency for c in book.cells) + book.not_found_frequency == \
        pytest.approx(1.0)


def test_empirical_codebook_from_samples(model):
    rng = np.random.default_rng(4)
    r = rng.uniform(0.05, 4.3, 3000)
    b = rng.uniform(-math.pi, math.pi, 3000)
    x, y = r * np.cos(b), r * np.sin(b)
    codes = model.expected_code(x, y)
    book = Codebook.from_samples(model.plan, x, y, codes)
    assert len(book.cells) == 16
    assert sum(c.frequency for c in book.cells) + book.not_found_frequency == \
        pytest.approx(1.0)
    for cell in book.cells:
        assert book.plan.flatten(model.expected_code(np.array(cell.x), np.array(cell.y))) \
            == cell.code
    with pytest.raises(ValueError):
        Codebook.from_samples(model.plan, x, y, codes[:10])


@pytest.mark.parametrize('kwargs', [{'r_max': -1.0}, {'dr': 0.0}, {'dbearing': float('nan')},
                                    {'dr': 1e-5}])
def test_generate_refuses_bad_sampling(model, kwargs):
    with pytest.raises(ValueError):
        Codebook.generate(model, **kwargs)
