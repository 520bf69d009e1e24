"""Reproduction of the paper's results, in the paper's units, beside the paper's own numbers.

Everything here is measured from the project's ROS-free modules (the sensor model, the
self-generated codebook, the headless evaluator) and reported in the paper's frame: cm and
degrees, x to the right, y forward, 90 deg straight ahead. The conversions go through
:mod:`rfid_core.units` only.

* Table 1: the 12 bits of a tag straight ahead, ordered as the paper prints them (12, 9, 6,
  3 dB, each at 45, 90, 135 deg), from :class:`rfid_core.sensor_model.RangeTableModel` (the
  localizer's default) and, for comparison, :class:`~rfid_core.sensor_model.LinkBudgetModel`,
  compared bit by bit with the paper's example at a few ranges.
* Fig. 1(b): the grid the codebook generates from the range-table model, its cells and nominal
  points (the paper has 22).
* Fig. 3 and Fig. 4: closed-loop trajectories from the paper's two starts, for the paper's
  alphas, with the paper's single-scan grid localizer and with the fused one.
* A "where ours differs and why" section written from the measured numbers.

:func:`write_report` writes ``REPRODUCTION.md`` and the PNG figures (matplotlib, Agg).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any

import numpy as np

from rfid_core.sensor_model import LinkBudgetModel, RangeTableModel, SensorModel
from rfid_core.units import (
    base_to_paper_xy,
    bearing_to_paper_angle,
    m_to_cm,
    paper_angle_to_bearing,
    paper_xy_to_base,
)
from rfid_eval.evaluate import Evaluator, RunResult, Scenario
from rfid_localizer.codebook import Codebook
from rfid_mpc_planner.config import MpcConfig

PAPER_INTENSITIES_DB = (12.0, 9.0, 6.0, 3.0)  # the order of the paper's Table 1
PAPER_ANGLES_DEG = (45.0, 90.0, 135.0)
PAPER_TABLE1 = '111 111 111 010'               # Table 1, same order
PAPER_CELLS = 22                               # nominal grid points of Fig. 1(b)
PAPER_EPS_CM = 30.0
TABLE1_RANGES_CM = (50.0, 90.0, 150.0, 250.0, 350.0)


@dataclass(frozen=True)
class PaperCase:
    """One trajectory the paper reports, and what it says about it."""

    figure: str
    target_cm: tuple[float, float]
    alpha: float
    paper_windows: int | None
    paper_time_s: float | None
    paper_says: str


PAPER_CASES: tuple[PaperCase, ...] = (
    PaperCase('Fig. 3(a)', (150.0, 120.0), 0.3, 6, 60.0, 'travels for 60 s'),
    PaperCase('Fig. 3(b)', (150.0, 120.0), 0.7, 2, 20.0, 'travels for 20 s'),
    PaperCase('Fig. 4(a)', (150.0, 50.0), 0.5, 3, None, 'reaches the target within 3 steps'),
    PaperCase('Fig. 4(b)', (150.0, 50.0), 0.7, None, None,
              'fails to stop in the vicinity: inside the eps circle the target angle goes '
              'over 180 deg'),
)
METHODS = ('grid', 'fused')


# -- Table 1 -------------------------------------------------------------------------------

def _paper_bits(model: SensorModel, r_cm: np.ndarray, theta_deg: float) -> list[str]:
    t = math.radians(theta_deg)
    pts = [paper_xy_to_base(float(r) * math.cos(t), float(r) * math.sin(t)) for r in r_cm]
    codes = model.expected_code(np.array([p[0] for p in pts]), np.array([p[1] for p in pts]))
    plan = model.plan
    angles = np.asarray(plan.angles)
    rows = [plan.intensities_db.index(db) for db in PAPER_INTENSITIES_DB]
    cols = [int(np.argmin(np.abs(angles - paper_angle_to_bearing(a)))) for a in PAPER_ANGLES_DEG]
    return [' '.join(''.join('1' if code[i, j] else '0' for j in cols) for i in rows)
            for code in codes]


def paper_order_bits(model: SensorModel, r_cm: float, theta_deg: float = 90.0) -> str:
    """The most likely 12 bits of a tag at (r_cm, theta_deg) in the paper's Table 1 order."""
    return _paper_bits(model, np.array([r_cm], dtype=float), theta_deg)[0]


def bits_agree(a: str, b: str) -> int:
    """How many of the 12 bits two patterns share."""
    return sum(x == y for x, y in zip(a.replace(' ', ''), b.replace(' ', ''), strict=True))


def range_interval_of(model: SensorModel, pattern: str, r_max_cm: float = 450.0,
                      step_cm: float = 1.0) -> tuple[float, float] | None:
    """The span of ranges straight ahead (cm) that give ``pattern``, or None."""
    grid = np.arange(step_cm, r_max_cm, step_cm)
    rs = [float(r) for r, b in zip(grid, _paper_bits(model, grid, 90.0), strict=True)
          if b == pattern]
    return (float(min(rs)), float(max(rs))) if rs else None


def table1(ranges_cm: Sequence[float] = TABLE1_RANGES_CM) -> list[dict[str, Any]]:
    """Rows: model, range, bits, bits agreeing with the paper's pattern."""
    rows = []
    for name, model in (('range table', RangeTableModel()), ('link budget', LinkBudgetModel())):
        for r in ranges_cm:
            bits = paper_order_bits(model, r)
            rows.append({'model': name, 'range_cm': float(r), 'bits': bits,
                         'agree': bits_agree(bits, PAPER_TABLE1),
                         'equal': bits == PAPER_TABLE1})
    return rows


# -- Fig. 1(b) -----------------------------------------------------------------------------

def grid_cells(codebook: Codebook) -> list[dict[str, float]]:
    """Nominal points in the paper's frame: x, y (cm), range (cm), angle (deg, 90 ahead)."""
    out = []
    for c in codebook.cells:
        xp, yp = base_to_paper_xy(c.x, c.y)
        out.append({'index': c.index, 'x_cm': xp, 'y_cm': yp, 'r_cm': m_to_cm(c.range),
                    'theta_deg': bearing_to_paper_angle(c.bearing),
                    'r_extent_cm': (m_to_cm(c.range_extent[0]), m_to_cm(c.range_extent[1])),
                    'theta_extent_deg': tuple(bearing_to_paper_angle(b)
                                              for b in c.bearing_extent)})
    return out


def plot_grid(codebook: Codebook, model: RangeTableModel, path: Path) -> None:
    """Fig. 1(b) in the paper's frame: cells as wedges, nominal points, rings, antenna lines."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.patches import Wedge
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    palette = plt.get_cmap('tab20').colors
    for c in grid_cells(codebook):
        lo, hi = sorted(c['theta_extent_deg'])
        r0, r1 = c['r_extent_cm']
        ax.add_patch(Wedge((0.0, 0.0), r1, lo, hi, width=r1 - r0, alpha=0.5,
                           facecolor=palette[c['index'] % len(palette)], edgecolor='k', lw=0.4))
        ax.plot(c['x_cm'], c['y_cm'], 'k.', ms=6)
        ax.annotate(str(c['index']), (c['x_cm'], c['y_cm']), textcoords='offset points',
                    xytext=(3, 3), fontsize=7)
    reach = m_to_cm(max(model.ranges))
    for a in PAPER_ANGLES_DEG:
        t = math.radians(a)
        ax.plot([0, reach * math.cos(t)], [0, reach * math.sin(t)], 'k--', lw=0.7)
    ax.set_aspect('equal')
    ax.set_xlim(-reach * 1.05, reach * 1.05)
    ax.set_ylim(-10, reach * 1.05)
    ax.set_xlabel('x (cm, right)')
    ax.set_ylabel('y (cm, forward)')
    ax.set_title(f'self-generated grid: {len(codebook.cells)} cells (paper: {PAPER_CELLS}); '
                 'dashed: antenna angles 45 / 90 / 135 deg')
    ax.grid(True, lw=0.3)
    fig.savefig(str(path), dpi=110, bbox_inches='tight')
    plt.close(fig)


# -- Fig. 3 and Fig. 4 ---------------------------------------------------------------------

def ideal_windows(r0_cm: float, alpha: float, eps_cm: float = PAPER_EPS_CM,
                  limit: int = 100) -> int:
    """Windows the split (4.1) needs with a perfect estimate: (1 - alpha)^k r0 < eps."""
    r, k = r0_cm, 0
    while r >= eps_cm and k < limit:
        r *= 1.0 - alpha
        k += 1
    return k


@dataclass
class CaseResult:
    """A paper case run with one localizer method, in the paper's units."""

    case: PaperCase
    method: str
    outcome: str
    success: bool
    windows: int
    travel_time_s: float
    final_range_cm: float
    closest_cm: float
    max_angle_in_eps_deg: float    # farthest target angle from 90 deg seen inside eps
    passed_tag: bool               # the target got behind the robot (angle outside 0..180)
    path_cm: list[tuple[float, float]] = field(default_factory=list)


def _in_eps_angles(r: RunResult, eps: float) -> list[float]:
    angles = [bearing_to_paper_angle(w.true_bearing) for w in r.log if w.true_range < eps]
    if r.final_range < eps:
        x, y, yaw = r.final_pose
        b = math.atan2(r.target[1] - y, r.target[0] - x) - yaw
        angles.append(bearing_to_paper_angle(b))
    return angles


def run_case(case: PaperCase, method: str, max_windows: int = 30) -> CaseResult:
    """The closed loop from a paper case, paper mode, noise-free reader."""
    s = Scenario(mode='paper', alpha=case.alpha, method=method, max_windows=max_windows)
    r = Evaluator(s).run(paper_xy_to_base(*case.target_cm))
    angles = _in_eps_angles(r, s.eps)
    worst = max(angles, key=lambda a: abs(a - 90.0)) if angles else math.nan
    poses = [w.pose for w in r.log] + [r.final_pose]
    return CaseResult(case, method, r.outcome, r.success, r.windows, r.travel_time,
                      m_to_cm(r.final_range), m_to_cm(r.closest_approach), worst,
                      any(a < 0.0 or a > 180.0 for a in angles),
                      [base_to_paper_xy(p[0], p[1]) for p in poses])


def plot_cases(results: Sequence[CaseResult], path: Path, title: str) -> None:
    """Trajectories in the paper's frame (cm), the tag and its eps circle, one panel per case."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    cases = list(dict.fromkeys(r.case for r in results))
    fig, axes = plt.subplots(1, len(cases), figsize=(6 * len(cases), 5), squeeze=False)
    for ax, case in zip(axes[0], cases, strict=True):
        tx, ty = case.target_cm
        ax.add_patch(plt.Circle((tx, ty), PAPER_EPS_CM, fill=False, ls='--', color='k'))
        ax.plot(tx, ty, 'r*', ms=12, label='tag')
        for r in results:
            if r.case != case:
                continue
            xs, ys = zip(*r.path_cm, strict=True)
            ax.plot(xs, ys, '.-', label=f'{r.method}: {r.windows} windows, {r.outcome}')
        ax.set_aspect('equal')
        ax.set_xlabel('x (cm)')
        ax.set_ylabel('y (cm)')
        ax.set_title(f'{case.figure}: target ({tx:g}, {ty:g}) cm, alpha {case.alpha}')
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.savefig(str(path), dpi=110, bbox_inches='tight')
    plt.close(fig)


# -- the report ----------------------------------------------------------------------------

def _span(span: tuple[float, float] | None, word: str = '') -> str:
    if span is None:
        return 'at no range'
    return f'{word} {span[0]:g} and {span[1]:g} cm'.strip() if word else \
        f'{span[0]:g} to {span[1]:g} cm'


def _fmt(v: float | None) -> str:
    return '-' if v is None or not math.isfinite(v) else f'{v:g}'


def write_report(out_dir: Path, table1_ranges_cm: Sequence[float] = TABLE1_RANGES_CM,
                 cases: Sequence[PaperCase] = PAPER_CASES,
                 methods: Sequence[str] = METHODS, max_windows: int = 30) -> dict[str, Any]:
    """Measure everything, write ``REPRODUCTION.md`` and the figures; return the figures."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model = RangeTableModel()
    codebook = Codebook.generate(model)
    rows = table1(table1_ranges_cm)
    cells = grid_cells(codebook)
    runs = [run_case(c, m, max_windows) for c in cases for m in methods]
    plot_grid(codebook, model, out_dir / 'fig1b_grid.png')
    figs = {'fig1b': 'fig1b_grid.png'}
    for fig in ('Fig. 3', 'Fig. 4'):
        sel = [r for r in runs if r.case.figure.startswith(fig)]
        if sel:
            name = f'fig{fig[-1]}_trajectories.png'
            plot_cases(sel, out_dir / name, f'{fig}: paper mode, grid and fused localizers')
            figs[fig] = name
    lb_span = range_interval_of(LinkBudgetModel(), PAPER_TABLE1)
    rt_span = range_interval_of(model, PAPER_TABLE1)
    cfg = MpcConfig()
    inner = min((c['r_cm'] for c in cells), default=math.nan)
    ahead = [r for r in rows if r['model'] == 'range table']

    md = ["# Reproduction of the paper's results",
          '',
          "Anuditaya, Uthaichana, Kaewkham-ai, ICCET 2012. Everything below is in the paper's "
          'frame and units (cm, degrees, x right, y forward, 90 deg straight ahead), measured '
          "with the project's own models and the headless evaluator (`rfid_eval.evaluate`: "
          'noise-free reader, paper mode, 10 s windows, eps = 30 cm). Regenerate with '
          '`python3 scripts/reproduce_paper.py`.',
          '',
          '## Table 1: the reading pattern of a tag straight ahead (90 deg)',
          '',
          f'Bits ordered as the paper prints them: 12, 9, 6, 3 dB, each at 45, 90, 135 deg. '
          f'Paper: `{PAPER_TABLE1}`.',
          '',
          '| model | range (cm) | bits | agree with the paper (of 12) |',
          '|---|---|---|---|']
    for r in rows:
        md.append(f"| {r['model']} | {r['range_cm']:g} | `{r['bits']}` | {r['agree']}"
                  f"{' (identical)' if r['equal'] else ''} |")
    md += ['',
           f"Straight ahead, the paper's pattern comes from the range-table model "
           f'{_span(rt_span, "between")} and from the link-budget model '
           f'{_span(lb_span, "between")}.',
           '',
           '## Fig. 1(b): the self-generated grid',
           '',
           f'{len(cells)} cells from the range-table model (paper: {PAPER_CELLS} nominal grid '
           f'points). Innermost nominal point at {inner:.1f} cm.',
           '',
           f'![grid]({figs["fig1b"]})',
           '',
           '| cell | x (cm) | y (cm) | r (cm) | angle (deg) | r extent (cm) |',
           '|---|---|---|---|---|---|']
    for c in cells:
        md.append(f"| {c['index']} | {c['x_cm']:.1f} | {c['y_cm']:.1f} | {c['r_cm']:.1f} | "
                  f"{c['theta_deg']:.1f} | {c['r_extent_cm'][0]:.0f} to "
                  f"{c['r_extent_cm'][1]:.0f} |")
    md += ['',
           '## Fig. 3 and Fig. 4: trajectories',
           '',
           'The column "ideal rule" is the number of windows the split (4.1) needs with a '
           "perfect estimate, (1 - alpha)^k r0 < eps; the paper's 60 s, 20 s and 3 steps fit it "
           'with 10 s windows.',
           '',
           '| figure | target (cm) | alpha | paper | ideal rule | localizer | outcome | '
           'windows | time (s) | final range (cm) | closest (cm) | target angle inside eps '
           '(deg) | passed the tag |',
           '|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in runs:
        c = r.case
        r0 = math.hypot(*c.target_cm)
        paper = c.paper_says
        md.append(f'| {c.figure} | ({c.target_cm[0]:g}, {c.target_cm[1]:g}) | {c.alpha} | '
                  f'{paper} | {ideal_windows(r0, c.alpha)} | {r.method} | {r.outcome} | '
                  f'{r.windows} | {r.travel_time_s:g} | {r.final_range_cm:.1f} | '
                  f'{r.closest_cm:.1f} | {_fmt(round(r.max_angle_in_eps_deg, 1))} | '
                  f'{"yes" if r.passed_tag else "no"} |')
    for fig in ('Fig. 3', 'Fig. 4'):
        if fig in figs:
            md += ['', f'![{fig}]({figs[fig]})']
    grid_runs = [r for r in runs if r.method == 'grid']
    fused_runs = [r for r in runs if r.method == 'fused']
    grid_fail = sum(not r.success for r in grid_runs)
    grid_closest = min((r.closest_cm for r in grid_runs), default=math.nan)
    fused_ok = sum(r.success for r in fused_runs)
    fused_windows = ', '.join(f'{r.case.figure} {r.windows}' for r in fused_runs)
    agree = ', '.join(f"{r['range_cm']:g} cm: {r['agree']}/12" for r in ahead)
    md += ['',
           '## Where ours differs and why',
           '',
           f'- **The sensor model.** The default range-table model has read ranges '
           f'{", ".join(f"{m_to_cm(x):g}" for x in model.ranges)} cm at 3, 6, 9, 12 dB and '
           f'beams {math.degrees(model.beam_half_width):g} deg either side of each antenna '
           f'angle, so a tag straight ahead lies on the edge of the 45 and 135 deg beams and is '
           f"found by them too; its bits agree with Table 1 at {agree}. The paper's pattern "
           f'(only the 90 deg read at 3 dB) needs beams narrower at low power, which the '
           f'link-budget model has ({_span(lb_span)}). The generated grid has '
           f'{len(cells)} cells, not {PAPER_CELLS}: the cells are the codes the model produces, '
           f'not drawn.',
           f'- **The single-scan grid cannot see the last metre.** The innermost cell spans 0 to '
           f'{m_to_cm(model.ranges[0]):g} cm and its nominal point is {inner:.1f} cm out, more '
           f'than eps = {PAPER_EPS_CM:g} cm: the grid estimate never says "inside eps", so the '
           f"paper's stop rule never fires. {grid_fail} of {len(grid_runs)} grid runs did not "
           f"arrive; they passed within {grid_closest:.1f} cm of the tag. The paper's "
           f'simulation used the true position plus bounded noise instead. The fused '
           f'localizer (recursive Bayes over scans and odometry) arrived in {fused_ok} of '
           f'{len(fused_runs)} cases (windows: {fused_windows}); it needs more windows than the '
           f'ideal rule because below one metre it closes in with short steps until range + '
           f'0.5 sigma < eps.',
           f"- **The frame convention.** The paper's frame (y forward, x right, 90 deg ahead, "
           f'cm) is converted to REP 103 (x forward, y left, bearing 0 ahead, m) in '
           f'`rfid_core/units.py` only: (150, 120) cm is '
           f'({paper_xy_to_base(150.0, 120.0)[0]:g}, {paper_xy_to_base(150.0, 120.0)[1]:g}) m, '
           f"and the paper's target angle 180 deg (the tag level with the robot, on its left) "
           f'is bearing {math.degrees(paper_angle_to_bearing(180.0)):g} deg. Every figure and '
           f'table here is converted back.',
           f'- **The well-posed cost.** With the split (4.1) applied to r the optimum drives onto '
           f"the tag, where the final bearing is undefined (the knife edge behind the paper's "
           f'Fig. 4(b): the target angle passes 180 deg). Here the split applies to '
           f'r - {m_to_cm(cfg.standoff):g} cm (the stand-off, inside eps), the heading term is '
           f'gated off inside the stop circle, and a window never drives through the near edge '
           f"of the estimate's uncertainty (see `rfid_mpc_planner/rfid_mpc_planner/mpc.py`). "
           + ('Measured at alpha 0.7 from (150, 50) cm: '
              + '; '.join(f'{r.method} {r.outcome}, passed the tag: '
                          f'{"yes" if r.passed_tag else "no"}, closest {r.closest_cm:.1f} cm'
                          for r in runs if r.case.figure == 'Fig. 4(b)') + '.'
              if any(r.case.figure == 'Fig. 4(b)' for r in runs) else ''),
           '']
    (out_dir / 'REPRODUCTION.md').write_text('\n'.join(md))
    return {'table1': rows, 'cells': cells, 'runs': runs, 'figures': figs,
            'link_budget_span_cm': lb_span, 'range_table_span_cm': rt_span}

