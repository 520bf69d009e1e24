import math

import pytest

from rfid_core.sensor_model import LinkBudgetModel, RangeTableModel
from rfid_eval.report import (
    bits_agree,
    grid_cells,
    ideal_windows,
    PAPER_CASES,
    paper_order_bits,
    PAPER_TABLE1,
    range_interval_of,
    run_case,
    table1,
    write_report,
)
from rfid_localizer.codebook import Codebook


def test_table1_bits_come_from_the_model_in_the_papers_order():
    assert PAPER_TABLE1 == '111 111 111 010'
    # the default range table: the side beams' edges reach straight ahead
    assert paper_order_bits(RangeTableModel(), 90.0) == '111 111 111 111'
    assert paper_order_bits(RangeTableModel(), 150.0) == '111 111 111 000'
    # narrower beams leave only the 90 deg reads
    narrow = RangeTableModel(beam_half_width=math.pi / 8)
    assert paper_order_bits(narrow, 90.0) == '010 010 010 010'
    # a tag ahead-right (paper 45 deg) at 2.5 m: 45 and 90 deg beams, 9 and 12 dB only
    assert paper_order_bits(narrow, 250.0, 45.0) == '100 100 000 000'
    # the link-budget model gives the paper's pattern near 1 m, and only there
    assert paper_order_bits(LinkBudgetModel(), 90.0) == PAPER_TABLE1
    lo, hi = range_interval_of(LinkBudgetModel(), PAPER_TABLE1)
    assert 60.0 < lo < 90.0 < hi < 130.0
    assert range_interval_of(RangeTableModel(), PAPER_TABLE1) is None
    assert bits_agree('111 111 111 111', PAPER_TABLE1) == 10


def test_table1_rows_compare_bit_by_bit():
    rows = table1((90.0, 350.0))
    assert len(rows) == 4
    for r in rows:
        model = RangeTableModel() if r['model'] == 'range table' else LinkBudgetModel()
        assert r['bits'] == paper_order_bits(model, r['range_cm'])
        assert r['agree'] == bits_agree(r['bits'], PAPER_TABLE1)
        assert r['equal'] == (r['agree'] == 12)
    assert [r['equal'] for r in rows] == [False, False, True, False]


def test_grid_in_the_papers_frame():
    cells = grid_cells(Codebook.generate(RangeTableModel()))
    assert len(cells) == 16
    for c in cells:
        assert c['r_cm'] == pytest.approx(math.hypot(c['x_cm'], c['y_cm']), rel=1e-9)
        assert 0.0 < c['theta_deg'] < 180.0 and c['y_cm'] > 0.0   # all ahead of the robot
        assert c['theta_deg'] == pytest.approx(math.degrees(math.atan2(c['y_cm'],
                                                                       c['x_cm'])))
    # the first ring lies 0 to 100 cm; the right-most cell is at the paper's small angles
    assert cells[0]['r_extent_cm'] == pytest.approx((0.0, 100.0))
    assert cells[0]['x_cm'] > 0.0


def test_ideal_rule_gives_the_papers_figures():
    assert ideal_windows(math.hypot(150, 120), 0.3) == 6    # 60 s
    assert ideal_windows(math.hypot(150, 120), 0.7) == 2    # 20 s
    assert ideal_windows(math.hypot(150, 50), 0.5) == 3     # "within 3 steps"
    assert ideal_windows(20.0, 0.5) == 0
    assert ideal_windows(100.0, 0.0, limit=7) == 7


def test_run_case_in_paper_units():
    case = PAPER_CASES[1]                                   # (150, 120) cm, alpha 0.7
    fused = run_case(case, 'fused')
    assert fused.success and fused.outcome == 'arrived' and not fused.passed_tag
    assert fused.final_range_cm < 30.0 and fused.travel_time_s == 10.0 * fused.windows
    assert fused.path_cm[0] == (0.0, 0.0) and len(fused.path_cm) == fused.windows + 1
    end = fused.path_cm[-1]
    assert math.hypot(end[0] - 150.0, end[1] - 120.0) == pytest.approx(fused.final_range_cm)
    # the single-scan grid never says "inside eps": it overshoots, as the paper's Fig. 4(b)
    grid = run_case(PAPER_CASES[3], 'grid', max_windows=10)
    assert not grid.success and grid.windows == 10 and grid.passed_tag


def test_write_report_small(tmp_path):
    out = write_report(tmp_path / 'r', table1_ranges_cm=(90.0,), cases=PAPER_CASES[1:2],
                       methods=('fused',), max_windows=10, paper_reader=False)
    md = (tmp_path / 'r' / 'REPRODUCTION.md').read_text()
    for section in ('## Table 1', '## Fig. 1(b)', '## Fig. 3 and Fig. 4',
                    '## Where ours differs and why'):
        assert section in md
    assert '| range table | 90 | `111 111 111 111` | 10 |' in md
    assert '| link budget | 90 | `111 111 111 010` | 12 (identical) |' in md
    assert '16 cells from the range-table model (paper: 22' in md
    assert out['figures'] == {'fig1b': 'fig1b_grid.png', 'Fig. 3': 'fig3_trajectories.png'}
    for name in out['figures'].values():
        assert (tmp_path / 'r' / name).read_bytes()[:4] == b'\x89PNG'
        assert f']({name})' in md
    run = out['runs'][0]
    assert f'| fused | arrived | {run.windows} |' in md
