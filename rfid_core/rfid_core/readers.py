"""Named reader presets: one name for the simulated reader, the localizer, the evaluator and
the bringup (``--reader NAME`` on their command lines, ``sensor.reader`` as a ROS parameter).

* ``default``: the project's reader, :class:`~rfid_core.sensor_model.RangeTableModel`'s
  defaults (read ranges 1, 2, 3, 4 m at 3, 6, 9, 12 dB, beams 45 deg either side of each
  antenna angle).
* ``paper``: a range table consistent with the paper's Table 1 and Fig. 1(b), derived below.

Derivation of ``paper`` (paper frame: 90 deg ahead; REP 103 bearing = paper angle - 90 deg).
A range table has one read range R_i and one beam half-width H_i per intensity i; its cells'
boundaries are the circles r = R_i and the rays at (antenna angle +- H_i). For every boundary
to lie on Fig. 1(b)'s rings (10, 50, 100, 150 ... 400 cm) and angle lines (every 22.5 deg),
each R_i is one of the rings and each H_i a multiple of 22.5 deg (the antenna angles 45, 90,
135 deg are multiples already).

* Table 1 (``111 111 111 010``: at 3 dB only the 90 deg read finds the tag, at 6, 9 and 12 dB
  all three do) for a tag straight ahead: straight ahead is 45 deg off the side antennas, so
  H_3dB < 45 deg <= H_6dB. With hard edges, 45 deg exactly would sit on the edge (a rounding
  decides), so H_3dB = 22.5 deg and H_6dB >= 67.5 deg; and the 3 dB read must reach the tag,
  so the code holds at every range below R_3dB.
* Inside eps: the grid localizer reports a cell's nominal point (the sample nearest the
  cell's centroid) with the cell's spread as its stddev, and the planner calls it arrived when
  range + 0.5 stddev < eps = 30 cm. The innermost cell is the 3 dB wedge from 0 to R_3dB;
  its centroid is at about 2/3 R_3dB and its radial spread about 0.24 R_3dB, so arrival needs
  R_3dB < 0.38 m: of the rings only 10 cm qualifies (50 cm puts the nominal point at 33 cm,
  outside eps, for ever).
* As close to 22 cells as works: the cells are the distinct codes, and with H_3dB = 22.5 deg
  the count depends only on the wider beams (not on which rings R_6dB and R_9dB are).
  H = 67.5, 67.5, 90 deg at 6, 9, 12 dB gives 28 cells, exactly 22 of them in the front half
  plane the paper draws; but its cells in the 10 to 50 cm band are 22.5 deg wide, their
  nominal points 33.5 to 34.5 cm out, and the grid (blind in that band) crosses it in steps of
  alpha (range - stand-off) = 5.9 cm at alpha 0.3, more than the 5 cm that count as touching:
  measured, from the paper's (150, 120) cm it touches the tag (closest 4.85 cm). H = 90 deg at
  6, 9 and 12 dB cuts each of the three outer rings at +-45, +-90 and +-135 deg into 5 sectors
  (15 cells), and inside 10 cm the 3 dB beams add 5 (sectors of 22.5 and 45 deg within
  +-67.5 deg): 20 cells, 14 of them ahead, the band's cells 90 deg wide with nominal points
  31.5 to 33.5 cm out, and steps of 5.0 cm at alpha 0.3 that never touch. (67.5 deg
  throughout gives 18 cells.) Four read ranges make four circles, so the figure's nine rings
  cannot all be boundaries either.
* The other two rings: 12 dB reaches the figure's outermost ring, R_12dB = 400 cm (the
  field the evaluator draws tags from), R_6dB = 50 cm is the ring after 10 cm (the blind band
  between R_3dB and R_6dB, where the grid cannot tell 11 cm from 49 cm, is as thin as the rings
  allow) and R_9dB = 200 cm halves the rest in range.

So ``paper`` reads 10, 50, 200, 400 cm at 3, 6, 9, 12 dB with beams 22.5, 90, 90, 90 deg
either side of each antenna angle.
"""

from __future__ import annotations

from collections.abc import Mapping
import math

from rfid_core.sensor_model import RangeTableModel

DEFAULT = 'default'
PAPER = 'paper'

# name -> the range table's shape (read ranges (m) and beam half-widths (rad), per intensity)
_SHAPES: Mapping[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    DEFAULT: ((1.0, 2.0, 3.0, 4.0), (math.pi / 4.0,) * 4),
    PAPER: ((0.10, 0.50, 2.00, 4.00),
            (math.radians(22.5), math.radians(90.0), math.radians(90.0), math.radians(90.0))),
}
READERS: tuple[str, ...] = tuple(_SHAPES)


def reader_model(name: str = DEFAULT, p_miss: float = 0.0, p_false: float = 0.0,
                 edge_width: float = 0.0) -> RangeTableModel:
    """The preset reader ``name`` with these read errors and edges; ValueError if unknown."""
    if name not in _SHAPES:
        raise ValueError(f'reader must be one of {list(READERS)}, got {name!r}')
    ranges, half_widths = _SHAPES[name]
    # the default keeps its scalar beam, so its parameters read as they always have
    beam = half_widths[0] if len(set(half_widths)) == 1 else half_widths
    return RangeTableModel(ranges=ranges, beam_half_width=beam, p_miss=p_miss,
                           p_false=p_false, edge_width=edge_width)
