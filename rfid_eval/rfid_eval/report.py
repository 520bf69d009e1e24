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
* The paper reader (:mod:`rfid_core.readers`, ``paper``): its Table 1 code, its grid beside
  the default one, Fig. 3 and Fig. 4 with the grid, the oracle (:mod:`rfid_eval.oracle`) and
  the fused localizer on it, the same from other starting points, the trade-off over alpha
  (:mod:`rfid_eval.sweep`, when its results are given) and a "paper | ours | why they
  differ" table of every number the paper gives.

:func:`write_report` writes ``REPRODUCTION.md`` and the PNG figures (matplotlib, Agg).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any

import numpy as np

from rfid_core.readers import DEFAULT as DEFAULT_READER
from rfid_core.readers import PAPER as PAPER_READER
from rfid_core.readers import reader_model
from rfid_core.sensor_model import LinkBudgetModel, RangeTableModel, SensorModel
from rfid_core.units import (
    base_to_paper_xy,
    bearing_to_paper_angle,
    m_to_cm,
    paper_angle_to_bearing,
    paper_xy_to_base,
)
from rfid_eval.evaluate import AS_PRINTED, Evaluator, PAPER_TIMING, RunResult, Scenario
from rfid_eval.sweep import NEAR_EDGE
from rfid_localizer.codebook import Codebook
from rfid_mpc_planner.config import MpcConfig

PAPER_INTENSITIES_DB = (12.0, 9.0, 6.0, 3.0)  # the order of the paper's Table 1
PAPER_ANGLES_DEG = (45.0, 90.0, 135.0)
PAPER_TABLE1 = '111 111 111 010'               # Table 1, same order
PAPER_CELLS = 22                               # nominal grid points of Fig. 1(b)
PAPER_EPS_CM = 30.0
TABLE1_RANGES_CM = (50.0, 90.0, 150.0, 250.0, 350.0)
PAPER_RINGS_CM = (10.0, 50.0, 100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0)  # Fig. 1(b)
PAPER_ANGLE_LINES_DEG = tuple(22.5 * k for k in range(9))
PAPER_READER_METHODS = ('grid', 'oracle', 'fused')
# Other starting points across the field (paper frame, cm): ahead, both sides, near and far.
OTHER_STARTS_CM = ((0.0, 100.0), (0.0, 250.0), (0.0, 380.0), (100.0, 100.0), (-100.0, 100.0),
                   (-150.0, 120.0), (200.0, 200.0), (-250.0, 150.0), (300.0, 50.0),
                   (-300.0, 80.0), (50.0, 60.0), (-60.0, 300.0))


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


def plot_grid(codebook: Codebook, model: RangeTableModel, path: Path,
              title: str | None = None, paper_lines: bool = False) -> None:
    """Fig. 1(b) in the paper's frame: cells as wedges, nominal points, rings, antenna lines;
    ``paper_lines`` also draws the paper figure's rings and angle lines (dotted)."""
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
    if paper_lines:
        for ring in PAPER_RINGS_CM:
            ax.add_patch(Wedge((0.0, 0.0), ring, 0.0, 180.0, width=0.0, fill=False,
                               ls=':', lw=0.6, edgecolor='0.3'))
        for a in PAPER_ANGLE_LINES_DEG:
            t = math.radians(a)
            ax.plot([0, reach * math.cos(t)], [0, reach * math.sin(t)], ':', color='0.3',
                    lw=0.6)
    ax.set_aspect('equal')
    ax.set_xlim(-reach * 1.05, reach * 1.05)
    ax.set_ylim(-10, reach * 1.05)
    ax.set_xlabel('x (cm, right)')
    ax.set_ylabel('y (cm, forward)')
    ax.set_title(title or f'self-generated grid: {len(codebook.cells)} cells (paper: '
                 f'{PAPER_CELLS}); dashed: antenna angles 45 / 90 / 135 deg')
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


def run_case(case: PaperCase, method: str, max_windows: int = 30,
             reader: str = DEFAULT_READER, gate_heading: bool = True,
             **scenario: Any) -> CaseResult:
    """The closed loop from a paper case, paper mode, noise-free ``reader``; with
    ``gate_heading`` False the paper's cost as printed (its heading term inside eps too).
    ``scenario``: other :class:`Scenario` fields (e.g. :data:`NEAR_EDGE`)."""
    # the paper's planner as printed, on its clock (windows x 10 s), unless ``scenario`` asks
    # for more
    s = Scenario(mode='paper', alpha=case.alpha, method=method, max_windows=max_windows,
                 reader=reader, gate_heading=gate_heading,
                 **{**AS_PRINTED, **PAPER_TIMING, **scenario})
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
                 methods: Sequence[str] = METHODS, max_windows: int = 30,
                 paper_reader: bool = True, sweeps: Any = None, n_tags: int | None = None,
                 tradeoff_png: str | None = None) -> dict[str, Any]:
    """Measure everything, write ``REPRODUCTION.md`` and the figures; return the figures.

    ``paper_reader`` adds the sections on the paper reader; ``sweeps`` (the results of
    :func:`rfid_eval.sweep.run_sweep` over ``n_tags`` tags, drawn in ``tradeoff_png``) the
    trade-off."""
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
    extra: dict[str, Any] = {}
    if paper_reader:
        lines, extra = paper_reader_sections(out_dir, max_windows, sweeps, n_tags,
                                             tradeoff_png)
        md += lines
    (out_dir / 'REPRODUCTION.md').write_text('\n'.join(md))
    return {'table1': rows, 'cells': cells, 'runs': runs, 'figures': figs,
            'link_budget_span_cm': lb_span, 'range_table_span_cm': rt_span, **extra}



# -- the paper reader ----------------------------------------------------------------------

EXTRA_CASES: tuple[PaperCase, ...] = (
    PaperCase('Fig. 3 (alpha 0.5)', (150.0, 120.0), 0.5, None, None, '(not in the paper)'),
    PaperCase('Fig. 4 (alpha 0.3)', (150.0, 50.0), 0.3, None, None, '(not in the paper)'),
)




def other_starts(alphas: Sequence[float] = (0.3, 0.5, 0.7), method: str = 'grid',
                 starts_cm: Sequence[tuple[float, float]] = OTHER_STARTS_CM,
                 max_windows: int = 30, **scenario: Any) -> list[dict[str, Any]]:
    """The paper's system (paper reader, paper cost) from other starts: one row per start,
    the outcome per alpha. ``scenario``: other :class:`Scenario` fields."""
    rows = []
    for start in starts_cm:
        row: dict[str, Any] = {'target_cm': tuple(start), 'r_cm': math.hypot(*start)}
        for a in alphas:
            case = PaperCase('other', tuple(start), a, None, None, '')
            row[a] = run_case(case, method, max_windows, PAPER_READER, gate_heading=False,
                              **scenario)
        rows.append(row)
    return rows


def _starts_table(rows: Sequence[Mapping[str, Any]], alphas: Sequence[float]) -> list[str]:
    """Markdown rows of :func:`other_starts` and a line of how many arrived."""
    md = ['| start (cm) | r (cm) | ' + ' | '.join(f'alpha {a}' for a in alphas) + ' |',
          '|---|---|' + '---|' * len(alphas)]
    for row in rows:
        t = row['target_cm']
        md.append(f"| ({t[0]:g}, {t[1]:g}) | {row['r_cm']:.0f} | "
                  + ' | '.join(_case_cell(row[a]) for a in alphas) + ' |')
    ok = {a: sum(row[a].success for row in rows) for a in alphas}
    hit = {a: sum(_word(row[a]) == 'hit the tag' for row in rows) for a in alphas}
    win = {a: [row[a].windows for row in rows if row[a].success] for a in alphas}
    md += ['', 'Arrived: ' + ', '.join(
        f'alpha {a}: {ok[a]} of {len(rows)}'
        + (f' (mean {np.mean(win[a]):.1f} windows)' if win[a] else '')
        + f', {hit[a]} hit the tag' for a in alphas) + '.']
    return md


def _word(r: CaseResult) -> str:
    """How a case ended: arrived (a success), hit the tag, stopped outside eps, or the
    outcome."""
    if r.success:
        return 'arrived'
    if r.closest_cm < 5.0:
        return 'hit the tag'
    return 'stopped outside eps' if r.outcome == 'arrived' else str(r.outcome)


def _case_cell(r: CaseResult) -> str:
    return f'{_word(r)}, {r.windows} w, {r.final_range_cm:.0f} cm'


def paper_reader_sections(out_dir: Path, max_windows: int = 30,
                          sweeps: Any = None, n_tags: int | None = None,
                          tradeoff_png: str | None = None,
                          methods: Sequence[str] = PAPER_READER_METHODS,
                          starts_cm: Sequence[tuple[float, float]] = OTHER_STARTS_CM
                          ) -> tuple[list[str], dict[str, Any]]:
    """The report's sections on the paper reader (markdown lines) and what they measured."""
    from rfid_eval.oracle import cell_bound

    paper = reader_model(PAPER_READER)
    default = reader_model(DEFAULT_READER)
    cb_paper = Codebook.generate(paper)
    cb_default = Codebook.generate(default)
    plot_grid(cb_paper, paper, out_dir / 'fig1b_grid_paper.png',
              f'paper reader: {len(cb_paper.cells)} cells (paper: {PAPER_CELLS}); dotted: the '
              "paper figure's rings and angle lines", paper_lines=True)
    plot_grid(cb_default, default, out_dir / 'fig1b_grid_default.png',
              f"default reader: {len(cb_default.cells)} cells; dotted: the paper figure's "
              'rings and angle lines', paper_lines=True)
    cells = grid_cells(cb_paper)
    ahead = sum(0.0 <= c['theta_deg'] <= 180.0 for c in cells)
    span = range_interval_of(paper, PAPER_TABLE1, step_cm=0.5)
    cases = (*PAPER_CASES, *EXTRA_CASES)
    runs = [run_case(c, m, max_windows, PAPER_READER, gate_heading=False)
            for c in cases for m in methods]
    for fig in ('Fig. 3', 'Fig. 4'):
        plot_cases([r for r in runs if r.case.figure.startswith(fig)],
                   out_dir / f'fig{fig[-1]}_paper_reader.png',
                   f"{fig} on the paper reader: paper mode, the paper's cost; grid, oracle, "
                   'fused')
    others = other_starts(max_windows=max_windows, starts_cm=starts_cm)
    clamped_cases = [c for c in cases if c.figure.startswith(('Fig. 3', 'Fig. 4'))]
    clamped = [run_case(c, 'grid', max_windows, PAPER_READER, gate_heading=False, **NEAR_EDGE)
               for c in clamped_cases]
    clamped_others = other_starts(max_windows=max_windows, starts_cm=starts_cm, **NEAR_EDGE)
    inner = [c for c in cells if c['r_extent_cm'][1] <= 10.0 + 1e-6]
    bits = {r: paper_order_bits(paper, r) for r in (5.0, 9.0, 30.0, 100.0, 300.0)}

    md = ['', '## The paper reader', '',
          'A reader preset `paper` (`rfid_core/readers.py`; `--reader paper` for the evaluator, '
          '`scripts/reproduce_paper.py`, `scripts/bringup.py`; `sensor.reader: paper` for the '
          'reader and localizer nodes) whose range table is derived from Table 1 and Fig. 1(b):',
          '',
          '| intensity (dB) | 3 | 6 | 9 | 12 |', '|---|---|---|---|---|',
          '| read range (cm) | ' + ' | '.join(f'{m_to_cm(r):g}' for r in paper.ranges) + ' |',
          '| beam half-width (deg) | ' + ' | '.join(f'{math.degrees(h):g}'
                                                    for h in paper.beam_half_widths) + ' |',
          '',
          "- **Boundaries on the figure.** A range table's cells are bounded by the circles "
          'r = R_i and the rays at antenna angle +- H_i. Every R_i is one of the rings (10, '
          '50, 100 ... 400 cm) and every H_i a multiple of 22.5 deg, so every boundary lies on '
          "one of Fig. 1(b)'s rings and angle lines (dotted in the figure below).",
          '- **Table 1.** Straight ahead is 45 deg off the side antennas. Only the 90 deg read '
          'at 3 dB and all three at 6, 9, 12 dB means H_3dB < 45 deg <= H_6dB; 45 exactly '
          'would be the edge of a hard beam, so H_3dB = 22.5 and H_6dB >= 67.5 deg, and the 3 '
          f"dB read must reach the tag: the code is Table 1's at every range up to "
          f'{_span(span)} straight ahead (measured: '
          + ', '.join(f'{r:g} cm `{b}`' for r, b in bits.items()) + ').',
          "- **Inside eps.** The grid reports a cell's nominal point (nearest its centroid) "
          "with the cell's spread, and the planner arrives once range + 0.5 stddev < eps = 30 "
          'cm. The innermost cell is the 3 dB wedge from 0 to R_3dB, centroid near 2/3 R_3dB, '
          'spread near 0.24 R_3dB: arrival needs R_3dB < 38 cm, and of the rings only 10 cm '
          'qualifies (50 cm would put the nominal point at 33 cm for ever, as the default '
          f"reader's 1 m puts it at 65 cm). Innermost cells: {len(inner)}, nominal points at "
          + ', '.join(f"{c['r_cm']:.1f} cm" for c in inner) + '.',
          f'- **{len(cb_paper.cells)} cells, {ahead} ahead.** The cells are the distinct '
          'codes. H = 90 deg at 6, 9, 12 dB cuts each outer ring at +-45, +-90, +-135 deg '
          '(REP 103) into 5 sectors (15 cells); inside 10 cm the 3 dB beams add 5: '
          f'{len(cb_paper.cells)} cells, {ahead} with their nominal point ahead (0 to 180 '
          f'deg; the paper: {PAPER_CELLS}), {len(cells) - ahead} behind, where the side beams '
          'reach. H = 67.5, 67.5, 90 deg would give 28 cells, exactly 22 ahead, but its '
          'cells in the blind 10 to 50 cm band are 22.5 deg wide with nominal points at 34 cm, '
          'so the grid crosses the band in steps of 5.9 cm at alpha 0.3, more than the 5 cm '
          'that count as touching: measured, it touches the tag from (150, 120) cm (closest '
          "4.85 cm). Here the band's cells are 90 deg wide, nominal points at 31.5 to 33.5 "
          'cm, steps of 5.0 cm. Four read ranges make four circles, so the nine rings cannot '
          'all be boundaries either.',
          '- **The other rings.** 12 dB reaches the outermost ring (400 cm, the field the '
          'Monte Carlo draws tags from); 6 dB the ring after 10 cm (50 cm: the band where the '
          'grid cannot tell 11 cm from 49 cm is as thin as the rings allow); 9 dB 200 cm, '
          'halving the rest.',
          '',
          '| paper reader | default reader |', '|---|---|',
          '| ![paper grid](fig1b_grid_paper.png) | ![default grid](fig1b_grid_default.png) |',
          '',
          '| cell | x (cm) | y (cm) | r (cm) | angle (deg) | r extent (cm) | angle extent (deg) '
          '| l(r) of the oracle (cm) |',
          '|---|---|---|---|---|---|---|---|']
    for c, cell in zip(cells, cb_paper.cells, strict=True):
        lo, hi = sorted(c['theta_extent_deg'])
        bound = m_to_cm(cell_bound(cb_paper, paper, cell.x, cell.y))
        md.append(f"| {c['index']} | {c['x_cm']:.1f} | {c['y_cm']:.1f} | {c['r_cm']:.1f} | "
                  f"{c['theta_deg']:.1f} | {c['r_extent_cm'][0]:.0f} to "
                  f"{c['r_extent_cm'][1]:.0f} | {lo:.1f} to {hi:.1f} | {bound:.1f} |")
    md += ['', '## Fig. 3 and Fig. 4 on the paper reader', '',
           "Paper mode with the paper's cost as printed (its heading term is kept inside eps, "
           "`--no-gate-heading`: with the project's gate the grid's constant estimate inside "
           'the 10 to 50 cm band leaves the heading free, and the robot circles the tag), '
           'noise-free paper reader. `oracle`: the true position plus an error uniform in a '
           "disc of radius l(r), half the smaller side of the grid cell the tag is in (the "
           "paper's N_l(r); `--method oracle`).", '',
           '| figure | target (cm) | alpha | paper | ideal rule | localizer | outcome | windows '
           '| time (s) | final range (cm) | closest (cm) | target angle inside eps (deg) '
           '| passed the tag |',
           '|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    for r in runs:
        c = r.case
        md.append(f'| {c.figure} | ({c.target_cm[0]:g}, {c.target_cm[1]:g}) | {c.alpha} | '
                  f'{c.paper_says} | {ideal_windows(math.hypot(*c.target_cm), c.alpha)} | '
                  f'{r.method} | {_word(r)} | '
                  f'{r.windows} | {r.travel_time_s:g} | {r.final_range_cm:.1f} | '
                  f'{r.closest_cm:.1f} | {_fmt(round(r.max_angle_in_eps_deg, 1))} | '
                  f'{"yes" if r.passed_tag else "no"} |')
    md += ['', '![Fig. 3, paper reader](fig3_paper_reader.png)', '',
           '![Fig. 4, paper reader](fig4_paper_reader.png)', '',
           '### Other starting points', '',
           "The paper's system (grid, paper reader, paper cost, noise-free) from starts across "
           'the field; each cell: outcome, windows, final true range.', '',
           *_starts_table(others, (0.3, 0.5, 0.7)),
           '', "### The paper's system with the near-edge clamp", '',
           "The grid's estimate in the 10 to 50 cm band is its cell's nominal point, 31.5 to "
           '33.5 cm out, wherever in the band the tag is, so a step of alpha (range - '
           'stand-off) taken from just outside 10 cm lands on the tag: 9 cm at alpha 0.5, '
           "more than the 5 cm that count as touching. The planner's near-edge clamp "
           f"(`use_range_lower: true`, `min_distance: {NEAR_EDGE['min_distance']:g}`, "
           f"`creep: {NEAR_EDGE['creep']:g}` on the planner node; `--use-range-lower "
           f"--min-distance {NEAR_EDGE['min_distance']:g} --creep {NEAR_EDGE['creep']:g}` "
           "for the evaluator) keeps every window short of the cell's inner edge less 5 cm, "
           'and where a cell reaches the robot (the side cells beyond the 3 dB beams) turns '
           'to the estimate without driving, so the next scan sees the tag ahead, where the 3 '
           'dB beam tells the band from the innermost cells. Same runs otherwise (grid, paper '
           'reader, paper cost, noise-free).', '',
           '| figure | target (cm) | alpha | paper | outcome | windows | time (s) '
           '| final range (cm) | closest (cm) | passed the tag |',
           '|---|---|---|---|---|---|---|---|---|---|']
    for r in clamped:
        c = r.case
        md.append(f'| {c.figure} | ({c.target_cm[0]:g}, {c.target_cm[1]:g}) | {c.alpha} | '
                  f'{c.paper_says} | {_word(r)} | {r.windows} | {r.travel_time_s:g} | '
                  f'{r.final_range_cm:.1f} | {r.closest_cm:.1f} | '
                  f'{"yes" if r.passed_tag else "no"} |')
    md += ['', 'From the other starts:', '', *_starts_table(clamped_others, (0.3, 0.5, 0.7))]
    if sweeps:
        from rfid_eval.sweep import markdown_table
        md += ['', '## The trade-off over alpha', '',
               f'`rfid_eval/sweep.py`, {n_tags} tags per preset (uniform by area, 0.5 to 4 m, '
               '+-90 deg; seed 1; 30 windows at most). Success: arrived, final true range < '
               'eps, never closer than 5 cm. Time to arrival: the mean over the successful '
               'runs, with a 95 % interval of that mean.', '']
        if tradeoff_png:
            md += [f'![trade-off]({tradeoff_png})', '']
        for preset, summaries in sweeps.items():
            md += [f'### {preset}', '', markdown_table(summaries), '']
    md += paper_table(runs, cb_paper, cb_default, span, sweeps)
    return md, {'paper_cells': cells, 'paper_runs': runs, 'other_starts': others,
                'paper_span_cm': span, 'near_edge_runs': clamped,
                'near_edge_other_starts': clamped_others}


def _run(runs: Sequence[CaseResult], target: tuple[float, float], alpha: float,
         method: str) -> CaseResult | None:
    return next((r for r in runs if r.case.target_cm == target and r.case.alpha == alpha
                 and r.method == method), None)


def paper_table(runs: Sequence[CaseResult], cb_paper: Codebook, cb_default: Codebook,
                span: tuple[float, float] | None, sweeps: Any = None) -> list[str]:
    """The "paper | ours | why they differ" table of every number the paper gives."""
    def case(target: tuple[float, float], alpha: float) -> str:
        parts = []
        for m in PAPER_READER_METHODS:
            r = _run(runs, target, alpha, m)
            if r is not None:
                parts.append(f'{m}: {r.windows} w, {_word(r)}'
                             + (', passed the tag' if r.passed_tag else ''))
        return '; '.join(parts)

    def exact(target: tuple[float, float], alpha: float) -> str:
        s = Scenario(mode='paper', alpha=alpha, method='oracle', oracle_error=0.0,
                     reader=PAPER_READER, gate_heading=False, levels=4, **PAPER_TIMING)
        r = Evaluator(s).run(paper_xy_to_base(*target))
        return (f'with the exact truth (`--method oracle --oracle-error 0`): {r.windows} '
                f'windows, {"arrived" if r.success else r.outcome}; ')

    split = ('the split (4.1) applies to r - 15 cm here (the stand-off), so r shrinks toward '
             '15 cm, not 0, and takes a window more than (1 - alpha)^k r0 < eps')
    cfg = MpcConfig()
    rows = [
        ('intensities 3, 6, 9, 12 dB', 'the same four levels', 'relative dB; their ranges are '
         "the preset's"),
        ('angles 45, 90, 135 deg', '-45, 0, +45 deg (REP 103)', 'the same angles, other frame'),
        ('Table 1: `111 111 111 010`', f'paper reader: identical straight ahead up to '
         f'{_span(span)}; default reader: at no range; link budget: '
         f'{_span(range_interval_of(LinkBudgetModel(), PAPER_TABLE1))}',
         'the paper gives no range for its example; the paper reader fits it by its narrow '
         '3 dB beam'),
        ('22 nominal grid points', f'paper reader {len(cb_paper.cells)} cells, '
         f'{sum(abs(c.bearing) <= math.pi / 2 for c in cb_paper.cells)} ahead; default '
         f'{len(cb_default.cells)}', 'cells are the codes a model produces; 4 read '
         "ranges make 4 circles, not the figure's 9 rings"),
        ('rings 10, 50 ... 400 cm; angle lines every 22.5 deg', 'paper reader boundaries at '
         '10, 50, 200, 400 cm and at +-22.5, +-45, +-67.5, +-90, +-135 deg (REP 103)',
         'a subset: one circle per intensity'),
        ('eps = 30 cm', f'{m_to_cm(cfg.eps):g} cm', '-'),
        ('2-step horizon, w_r,k+1 = 0', f'horizon {cfg.horizon}, w_r = {cfg.w_r}', '-'),
        ('split (4.1) [alpha r, (1 - alpha) r]', f'applied to r - {m_to_cm(cfg.standoff):g} cm '
         '(the stand-off)', 'the plan ends inside eps, not on the tag'),
        ('(150, 120), alpha 0.3: 60 s (6 windows)', case((150.0, 120.0), 0.3),
         exact((150.0, 120.0), 0.3) + split + "; grid: the estimate is a cell's nominal "
         'point, so steps are shares of a wrong range'),
        ('(150, 120), alpha 0.7: 20 s (2 windows)', case((150.0, 120.0), 0.7),
         exact((150.0, 120.0), 0.7) + split + '; the planner arrives on range + 0.5 stddev '
         '< eps of the estimate, not on the true range'),
        ('(150, 50), alpha 0.5: within 3 steps', case((150.0, 50.0), 0.5),
         exact((150.0, 50.0), 0.5) + split + '; the grid is blind between 10 and 50 cm'),
        ('(150, 50), alpha 0.7: fails to stop, angle over 180 deg inside eps',
         case((150.0, 50.0), 0.7), 'the grid, blind between 10 and 50 cm, crosses that band '
         'in steps of 0.7 (nominal range - stand-off) = 12 cm and reaches or passes the tag '
         "(the paper's Fig. 4(b)); the oracle and the fused localizer see the band and stop"),
        ('10 s windows (inferred)', f'{cfg.window:g} s', '-'),
    ]
    if sweeps:
        bench = sweeps.get('noise-free') or next(iter(sweeps.values()))
        from rfid_eval.sweep import strategy_name
        pts = []
        for a in (0.3, 0.7):
            s = bench.get(strategy_name('grid, paper reader', a))
            if s:
                pts.append(f'alpha {a}: {100 * s["success_rate"]:.0f} % in '
                           f'{s["arrival_time_mean"]:.0f} s')
        rows.append(('conclusion: conservative is robust, aggressive fast',
                     'grid, paper reader, noise-free: ' + '; '.join(pts),
                     'measured over the field, see the trade-off'))
    md = ['', '## Paper | ours | why they differ', '', '| paper | ours | why they differ |',
          '|---|---|---|']
    md += [f'| {a} | {b} | {c} |' for a, b, c in rows]
    return md + ['']
