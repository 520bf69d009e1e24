"""The self-generated polar grid: every code the sensor model produces, and where it comes from.

:meth:`Codebook.generate` samples the plane around the robot on a fine polar grid, takes the
code each sample is most likely to give (P(found) > 0.5 per read) and makes one :class:`Cell`
of every distinct code but the all-false one (the "not seen" region, which is no cell). A
cell's nominal point is the sample of the cell nearest its area-weighted centroid, so it lies
inside the cell even when the cell is a crescent; this is the paper's estimate for that code.

A cell's ``range_stddev``, ``bearing_stddev`` and ``cov`` are the area-weighted spread of its
samples about the nominal point: the error one makes by reporting the nominal point for a tag
uniformly placed in the cell. Bearing statistics are circular (deviations wrapped).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rfid_core.sensor_model import ScanPlan, SensorModel

YAML_FORMAT = 'rfid_localizer/codebook'
YAML_VERSION = 1
MAX_SAMPLES = 5_000_000
_BIT_FLOOR = 1e-3  # read error rates below this are treated as this when decoding


@dataclass(frozen=True)
class Cell:
    """One area of the polar grid: a code and the nominal point reported for it."""

    index: int
    code: tuple[bool, ...]
    x: float
    y: float
    range: float
    bearing: float
    range_stddev: float
    bearing_stddev: float
    cov: tuple[tuple[float, float], tuple[float, float]]
    range_extent: tuple[float, float]
    bearing_extent: tuple[float, float]
    area: float
    frequency: float


@dataclass(frozen=True)
class Decoded:
    """What a code says: the cell (if any), and whether the code matched it exactly."""

    found: bool
    cell: Cell | None
    exact: bool
    log_likelihood: float


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


# Codes are packed into int64 keys: a plan of more reads (e.g. 16 levels x 4 angles) does not
# fit and is refused rather than silently merging codes.
MAX_READS = 62


def _pack(flat_codes: np.ndarray) -> np.ndarray:
    if flat_codes.shape[-1] > MAX_READS:
        raise ValueError(f'a codebook holds codes of at most {MAX_READS} reads, got '
                         f'{flat_codes.shape[-1]}')
    weights = np.left_shift(np.int64(1), np.arange(flat_codes.shape[-1], dtype=np.int64))
    return flat_codes.astype(np.int64) @ weights


def _cells_from_samples(plan: ScanPlan, x: np.ndarray, y: np.ndarray, keys: np.ndarray,
                        w: np.ndarray, total_weight: float, area_scale: float,
                        half_dr: float = 0.0, half_db: float = 0.0) -> tuple[list[Cell],
                                                                              dict[int, int]]:
    """Cells from weighted samples; ``keys`` are packed codes, 0 (all false) dropped."""
    keep = keys != 0
    x, y, keys, w = x[keep], y[keep], keys[keep], w[keep]
    if keys.size == 0:
        return [], {}
    uniq, lab = np.unique(keys, return_inverse=True)
    n = uniq.size
    area = np.bincount(lab, w, n)
    cx = np.bincount(lab, w * x, n) / area
    cy = np.bincount(lab, w * y, n) / area
    d2 = (x - cx[lab]) ** 2 + (y - cy[lab]) ** 2
    order = np.lexsort((d2, lab))
    starts = np.searchsorted(lab[order], np.arange(n))
    nominal = order[starts]
    nx, ny = x[nominal], y[nominal]
    nr, nb = np.hypot(nx, ny), np.arctan2(ny, nx)
    r = np.hypot(x, y)
    dr = r - nr[lab]
    db = _wrap(np.arctan2(y, x) - nb[lab])
    ex, ey = x - nx[lab], y - ny[lab]

    def wmean(v: np.ndarray) -> np.ndarray:
        return np.bincount(lab, w * v, n) / area

    sxx, sxy, syy = wmean(ex * ex), wmean(ex * ey), wmean(ey * ey)
    r_sd, b_sd = np.sqrt(wmean(dr * dr)), np.sqrt(wmean(db * db))
    by_lab = np.argsort(lab, kind='stable')
    bounds = np.searchsorted(lab[by_lab], np.arange(n))
    r_min = np.minimum.reduceat(r[by_lab], bounds) - half_dr
    r_max = np.maximum.reduceat(r[by_lab], bounds) + half_dr
    b_min = np.minimum.reduceat(db[by_lab], bounds) - half_db
    b_max = np.maximum.reduceat(db[by_lab], bounds) + half_db
    # readable order: ring by ring, right to left
    ranking = np.lexsort((np.round(nb, 6), np.round(nr, 6)))
    cells = []
    index_of_key: dict[int, int] = {}
    for idx, k in enumerate(ranking):
        key = int(uniq[k])
        code = tuple(bool((key >> b) & 1) for b in range(plan.n_reads))
        cells.append(Cell(
            index=idx, code=code, x=float(nx[k]), y=float(ny[k]), range=float(nr[k]),
            bearing=float(nb[k]), range_stddev=float(r_sd[k]), bearing_stddev=float(b_sd[k]),
            cov=((float(sxx[k]), float(sxy[k])), (float(sxy[k]), float(syy[k]))),
            range_extent=(float(max(r_min[k], 0.0)), float(r_max[k])),
            bearing_extent=(float(nb[k] + b_min[k]), float(nb[k] + b_max[k])),
            area=float(area[k] * area_scale), frequency=float(area[k] / total_weight)))
        index_of_key[key] = idx
    return cells, index_of_key


class Codebook:
    """The cells of a polar grid and the decoding of codes into them."""

    def __init__(self, plan: ScanPlan, cells: Sequence[Cell], not_found_frequency: float,
                 p_miss: float = 0.0, p_false: float = 0.0, r_max: float = math.nan,
                 labels: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        if not isinstance(plan, ScanPlan):
            raise ValueError('plan must be a ScanPlan')
        if plan.n_reads > 62:
            raise ValueError(f'at most 62 reads per scan are supported, got {plan.n_reads}')
        self.plan = plan
        self.cells = tuple(cells)
        for i, cell in enumerate(self.cells):
            if cell.index != i:
                raise ValueError(f'cell {i} has index {cell.index}')
            if len(cell.code) != plan.n_reads or not any(cell.code):
                raise ValueError(f'cell {i} has an invalid code {cell.code}')
        self.not_found_frequency = float(not_found_frequency)
        self.p_miss = float(p_miss)
        self.p_false = float(p_false)
        self.r_max = float(r_max)
        self._labels = labels
        self._by_code = {cell.code: cell for cell in self.cells}
        if len(self._by_code) != len(self.cells):
            raise ValueError('two cells share a code')
        self._expected = np.array([c.code for c in self.cells], dtype=bool).reshape(
            len(self.cells), plan.n_reads)
        freq = np.array([c.frequency for c in self.cells], dtype=float)
        self._log_prior = np.log(np.clip(freq, 1e-12, None))

    @property
    def not_found_code(self) -> tuple[bool, ...]:
        return (False,) * self.plan.n_reads

    @classmethod
    def generate(cls, model: SensorModel, r_max: float | None = None, dr: float = 0.01,
                 dbearing: float = math.radians(0.5)) -> Codebook:
        """Sample the model all around the robot out to ``r_max`` and make one cell per code."""
        if not isinstance(model, SensorModel):
            raise ValueError('model must be a SensorModel')
        r_max = model.max_range * 1.1 if r_max is None else r_max
        for name, v in (('r_max', r_max), ('dr', dr), ('dbearing', dbearing)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f'{name} must be a finite number > 0, got {v!r}')
        n_r = int(math.ceil(r_max / dr))
        n_b = max(int(round(2.0 * math.pi / dbearing)), 4)
        if n_r * n_b > MAX_SAMPLES:
            raise ValueError(f'{n_r} x {n_b} samples is too fine (max {MAX_SAMPLES})')
        db = 2.0 * math.pi / n_b
        rs = (np.arange(n_r) + 0.5) * dr
        bs = -math.pi + (np.arange(n_b) + 0.5) * db
        keys = np.empty((n_r, n_b), dtype=np.int64)
        chunk = max(1, 200_000 // n_b)
        cb, sb = np.cos(bs), np.sin(bs)
        for start in range(0, n_r, chunk):
            rr = rs[start:start + chunk, None]
            code = model.expected_code(rr * cb, rr * sb)
            keys[start:start + chunk] = _pack(code.reshape(code.shape[:2] + (-1,)))
        R, B = np.meshgrid(rs, bs, indexing='ij')
        w = (R * dr * db).ravel()
        x, y = (R * np.cos(B)).ravel(), (R * np.sin(B)).ravel()
        total = float(w.sum())
        flat_keys = keys.ravel()
        cells, index_of_key = _cells_from_samples(
            model.plan, x, y, flat_keys, w, total, 1.0, 0.5 * dr, 0.5 * db)
        lookup = np.vectorize(lambda k: index_of_key.get(int(k), -1), otypes=[np.int64])
        uniq, inv = np.unique(flat_keys, return_inverse=True)
        labels = lookup(uniq)[inv].reshape(n_r, n_b)
        nf = float(w[flat_keys == 0].sum() / total)
        return cls(model.plan, cells, nf, model.p_miss, model.p_false, r_max, (rs, bs, labels))

    @classmethod
    def from_samples(cls, plan: ScanPlan, x: Any, y: Any, codes: Any,
                     p_miss: float = 0.0, p_false: float = 0.0) -> Codebook:
        """An empirical codebook from recorded codes at known positions (equal weights).

        ``codes`` has shape (N,) + plan.shape or (N, n_reads). Frequencies are shares of the
        recordings; areas are unknown (NaN).
        """
        xa = np.asarray(x, dtype=float).ravel()
        ya = np.asarray(y, dtype=float).ravel()
        c = np.asarray(codes)
        if xa.size == 0 or xa.shape != ya.shape:
            raise ValueError('x and y must be non-empty and of one length')
        if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
            raise ValueError('x and y must be finite')
        if c.shape not in ((xa.size,) + plan.shape, (xa.size, plan.n_reads)):
            raise ValueError(f'codes must have shape ({xa.size}, {plan.n_reads}), got {c.shape}')
        flat = np.array([plan.validate_code(ci).reshape(-1) for ci in c.reshape(xa.size, -1)])
        keys = _pack(flat)
        w = np.ones_like(xa)
        cells, _ = _cells_from_samples(plan, xa, ya, keys, w, float(xa.size), math.nan)
        nf = float(np.mean(keys == 0))
        return cls(plan, cells, nf, p_miss, p_false, float(np.hypot(xa, ya).max()))

    def bit_log_likelihoods(self, code: Any) -> np.ndarray:
        """log P(code | cell) for every cell under independent read errors."""
        c = self.plan.validate_code(code).reshape(-1)
        pm = min(max(self.p_miss, _BIT_FLOOR), 0.5)
        pf = min(max(self.p_false, _BIT_FLOOR), 0.5)
        e = self._expected
        hit = (e & c).sum(axis=1)
        miss = (e & ~c).sum(axis=1)
        false = (~e & c).sum(axis=1)
        neg = (~e & ~c).sum(axis=1)
        return (hit * math.log1p(-pm) + miss * math.log(pm) + false * math.log(pf)
                + neg * math.log1p(-pf))

    def decode(self, code: Any) -> Decoded:
        """The cell a code names; the most likely cell if the model never produces it."""
        c = self.plan.validate_code(code)
        key = tuple(bool(b) for b in c.reshape(-1))
        pf = min(max(self.p_false, _BIT_FLOOR), 0.5)
        if not any(key):
            return Decoded(False, None, True, self.plan.n_reads * math.log1p(-pf))
        if not self.cells:
            return Decoded(False, None, False, -math.inf)
        ll = self.bit_log_likelihoods(c)
        cell = self._by_code.get(key)
        if cell is not None:
            return Decoded(True, cell, True, float(ll[cell.index]))
        best = int(np.argmax(ll + self._log_prior))
        return Decoded(True, self.cells[best], False, float(ll[best]))

    def cell_for_code(self, code: Any) -> Cell | None:
        """The cell with exactly this code, or None."""
        return self._by_code.get(self.plan.flatten(code))

    # -- persistence ---------------------------------------------------------------------

    def to_yaml(self, path: str | Path) -> None:
        """Write the codebook (not the sampled label grid) to a YAML file."""
        doc = {
            'format': YAML_FORMAT,
            'version': YAML_VERSION,
            'intensities_db': list(self.plan.intensities_db),
            'angles': list(self.plan.angles),
            'p_miss': self.p_miss,
            'p_false': self.p_false,
            'r_max': self.r_max,
            'not_found_frequency': self.not_found_frequency,
            'cells': [{
                'index': c.index,
                'code': ''.join('1' if b else '0' for b in c.code),
                'x': c.x, 'y': c.y, 'range': c.range, 'bearing': c.bearing,
                'range_stddev': c.range_stddev, 'bearing_stddev': c.bearing_stddev,
                'cov': [list(c.cov[0]), list(c.cov[1])],
                'range_extent': list(c.range_extent),
                'bearing_extent': list(c.bearing_extent),
                'area': c.area, 'frequency': c.frequency,
            } for c in self.cells],
        }
        Path(path).write_text(yaml.safe_dump(doc, sort_keys=False))

    @classmethod
    def from_yaml(cls, path: str | Path) -> Codebook:
        """Read a codebook written by :meth:`to_yaml`; ValueError if it is malformed."""
        try:
            doc = yaml.safe_load(Path(path).read_text())
        except yaml.YAMLError as exc:
            raise ValueError(f'{path}: not valid YAML: {exc}') from None
        if not isinstance(doc, dict) or doc.get('format') != YAML_FORMAT:
            raise ValueError(f'{path}: not a {YAML_FORMAT} file')
        if doc.get('version') != YAML_VERSION:
            raise ValueError(f'{path}: unsupported version {doc.get("version")!r}')
        try:
            plan = ScanPlan(tuple(doc['intensities_db']), tuple(doc['angles']))
            cells = []
            for c in doc['cells']:
                bits = str(c['code'])
                if len(bits) != plan.n_reads or set(bits) - {'0', '1'}:
                    raise ValueError(f'bad code {bits!r}')
                cov = c['cov']
                cells.append(Cell(
                    index=int(c['index']), code=tuple(b == '1' for b in bits),
                    x=float(c['x']), y=float(c['y']), range=float(c['range']),
                    bearing=float(c['bearing']), range_stddev=float(c['range_stddev']),
                    bearing_stddev=float(c['bearing_stddev']),
                    cov=((float(cov[0][0]), float(cov[0][1])),
                         (float(cov[1][0]), float(cov[1][1]))),
                    range_extent=(float(c['range_extent'][0]), float(c['range_extent'][1])),
                    bearing_extent=(float(c['bearing_extent'][0]),
                                    float(c['bearing_extent'][1])),
                    area=float(c['area']), frequency=float(c['frequency'])))
            return cls(plan, cells, float(doc['not_found_frequency']), float(doc['p_miss']),
                       float(doc['p_false']), float(doc['r_max']))
        except (KeyError, TypeError, IndexError) as exc:
            raise ValueError(f'{path}: malformed codebook: {exc!r}') from None
