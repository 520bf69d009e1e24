"""The paper's own simulation assumption as an estimator: the truth plus a bounded error.

The paper's simulation does not localize: "the estimated target position contains error,
r_k in N_l(r)", a neighbourhood of radius l of the true position, l growing with the range as
the polar grid's cells do. :class:`OracleEstimator` gives that a form for the evaluator only
(it needs the truth, so no node can run it): the estimate is the true position plus an error
uniform in the disc of radius ``l(r) = scale * half the smaller side of the grid cell the
tag is in`` (the cell's radial extent, or its arc width at the tag's range), so the error is
bounded by the grid's cell size at that range; a tag in no cell (not seen) is not found. The
reported stddevs are the disc's (l / 2 in range, l / 2 / r in bearing), and ``range_lower``
is the true range less l, never wrong.
"""

from __future__ import annotations

import math

import numpy as np

from rfid_core.sensor_model import SensorModel
from rfid_localizer.codebook import Codebook
from rfid_localizer.estimators import Estimate

ORACLE = 'oracle'


def cell_bound(codebook: Codebook, model: SensorModel, x: float, y: float) -> float:
    """l(r): half the smaller side of the grid cell the tag at ``x, y`` (m, base frame) is in;
    NaN when the tag is in no cell."""
    code = model.expected_code(np.array([x]), np.array([y]))[0]
    cell = codebook.cell_for_code(code)
    if cell is None:
        return math.nan
    r = math.hypot(x, y)
    radial = cell.range_extent[1] - cell.range_extent[0]
    arc = r * (cell.bearing_extent[1] - cell.bearing_extent[0])
    return 0.5 * min(radial, arc)


class OracleEstimator:
    """The truth plus an error bounded by the grid's cell size there (the paper's N_l(r))."""

    def __init__(self, model: SensorModel, codebook: Codebook, rng: np.random.Generator,
                 scale: float = 1.0) -> None:
        if not isinstance(rng, np.random.Generator):
            raise ValueError('rng must be a numpy.random.Generator')
        if isinstance(scale, bool) or not (isinstance(scale, (int, float))
                                           and math.isfinite(scale) and scale >= 0.0):
            raise ValueError(f'scale must be a finite number >= 0, got {scale!r}')
        self.model = model
        self.codebook = codebook
        self.rng = rng
        self.scale = float(scale)

    def observe(self, x: float, y: float) -> Estimate:
        """The estimate of a tag truly at ``x, y`` (m, the robot's base frame)."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f'the true position must be finite, got ({x}, {y})')
        code = tuple(bool(b) for b in self.model.expected_code(
            np.array([x]), np.array([y]))[0].reshape(-1))
        bound = cell_bound(self.codebook, self.model, x, y)
        if math.isnan(bound):
            return Estimate.not_found(code)
        r = math.hypot(x, y)
        radius = self.scale * bound
        # uniform in the disc of radius l: radius l sqrt(u), any direction
        rho = radius * math.sqrt(float(self.rng.random()))
        phi = 2.0 * math.pi * float(self.rng.random())
        ex, ey = x + rho * math.cos(phi), y + rho * math.sin(phi)
        er = math.hypot(ex, ey)
        sd = 0.5 * radius
        cell = self.codebook.cell_for_code(code)
        return Estimate(True, er, math.atan2(ey, ex), sd, sd / max(er, 1e-3), ex, ey, code,
                        cell.index if cell is not None else -1, True, max(0.0, r - radius))
