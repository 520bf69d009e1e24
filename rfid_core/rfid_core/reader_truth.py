"""Truth readers: simulated readers that differ from the localizer's belief as real ones do.

A :class:`TruthReader` is a :class:`~rfid_core.sensor_model.SensorModel` built on a base
model (a :class:`RangeTableModel`, a :class:`LinkBudgetModel`, or another TruthReader, whose
settings it merges): it is the base reader seen at an *effective geometry*,

* every read range times a scale (``range_scale`` times ``level_scale[i]`` times
  ``angle_scale[j]``: P(found) of read (i, j) at range r is the base's at r / scale),
* every beam's width times ``beam_scale`` (the base's P(found) at off-boresight angle
  ``phi / beam_scale``),
* its own ``p_miss`` / ``p_false`` (misses and false reads; None keeps the base's),
* multipath fading: a random margin X ~ N(0, fading_sigma_db) dB drawn in :meth:`sample`
  only (per read, per antenna angle or per scan; clipped at 4 sigma), which moves the read
  range of a forward-link-limited passive tag by ``10^(X/20)``. :meth:`p_found` stays the
  fade-free behaviour the localizer would be told; :meth:`p_found_faded` is the average over
  the fade.

Edges are overridden on the base (:func:`with_edges`); :func:`link_budget_like` and
:func:`range_table_like` make "the other kind of reader with the same boresight read ranges".

Per-run variation is a factory, ``TruthFactory = Callable[[np.random.Generator],
SensorModel]``: :class:`Fixed`, :class:`PerTagScale` (tag orientation or type) and
:class:`Realistic` (a real deployment, magnitudes and their sources in its docstring). They
are frozen dataclasses, so they pickle into a process pool and compare by value.

RSSI: :meth:`TruthReader.sample_with_rssi` reports it consistently with the fade that
decided the read (the same effective geometry in the reverse-link budget of
:class:`rfid_core.rssi.RssiModel`); :func:`sample_with_rssi` does so for any model and
:func:`rssi_model_for` gives the RSSI model that goes with a sensor model.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np

from rfid_core.rssi import log_bin_probability, RssiModel
from rfid_core.sensor_model import (
    LinkBudgetModel,
    model_from_params,
    RangeTableModel,
    SensorModel,
    SPEED_OF_LIGHT,
)

TruthFactory = Callable[[np.random.Generator], SensorModel]

FADING_PER = ('read', 'angle', 'scan')
FADE_CLIP_SIGMAS = 4.0
# The softness of a link budget standing for a hard-edged table (0.05 dB: P(found) falls from
# 0.99 to 0.01 within +-3 % of the read range)
HARD_SOFTNESS_DB = 0.05
# The clipped standard normal on a midpoint grid (p_found_faded): bins of 0.05, and the
# clipped tails' mass on the end points
_FADE_EDGES = np.linspace(-FADE_CLIP_SIGMAS, FADE_CLIP_SIGMAS, 161)
_FADE_Z = np.concatenate([[-FADE_CLIP_SIGMAS], 0.5 * (_FADE_EDGES[1:] + _FADE_EDGES[:-1]),
                          [FADE_CLIP_SIGMAS]])
_FADE_W = np.exp(log_bin_probability(np.concatenate([[-np.inf], _FADE_EDGES]),
                                     np.concatenate([_FADE_EDGES, [np.inf]])))


def _positive(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    if isinstance(value, bool) or not math.isfinite(v) or v <= 0.0:
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
    return v


def _scale_array(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be numbers, got {value!r}') from None
    if arr.shape not in ((), shape):
        raise ValueError(f'{name} must be a number or hold {shape[0]} values, got {arr.shape}')
    if not (np.all(np.isfinite(arr)) and np.all(arr > 0.0)):
        raise ValueError(f'{name} must be finite and > 0, got {arr.tolist()}')
    return np.broadcast_to(arr, shape).copy()


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class TruthReader(SensorModel):
    """A base reader seen at an effective geometry (see the module docstring).

    ``range_scale``: a number or a ``plan.shape`` array (per read); ``level_scale``: one per
    intensity; ``angle_scale``: one per antenna angle (all multiply). ``rssi``: the model
    its simulated RSSI comes from (default :func:`rssi_model_for` of the base). With every
    setting at its default the reader *is* its base: p_found and sample are bit-identical.
    """

    def __init__(self, base: SensorModel, range_scale: Any = 1.0,
                 level_scale: Sequence[float] | None = None,
                 angle_scale: Sequence[float] | None = None, beam_scale: float = 1.0,
                 p_miss: float | None = None, p_false: float | None = None,
                 fading_sigma_db: float = 0.0, fading_per: str = 'read',
                 rssi: RssiModel | None = None) -> None:
        if not isinstance(base, SensorModel):
            raise ValueError('base must be a SensorModel')
        self.plan = base.plan
        n_i, n_a = self.plan.shape
        scales = _scale_array('range_scale', range_scale, self.plan.shape)
        if level_scale is not None:
            scales = scales * _scale_array('level_scale', level_scale, (n_i,))[:, None]
        if angle_scale is not None:
            scales = scales * _scale_array('angle_scale', angle_scale, (n_a,))[None, :]
        beam = _positive('beam_scale', beam_scale)
        sigma = float(fading_sigma_db)
        if not math.isfinite(sigma) or not 0.0 <= sigma <= 20.0:
            raise ValueError(f'fading_sigma_db must be in [0, 20] dB, got {fading_sigma_db!r}')
        if fading_per not in FADING_PER:
            raise ValueError(f'fading_per must be one of {FADING_PER}, got {fading_per!r}')
        if isinstance(base, TruthReader):
            # merge instead of nesting, so the inner reader's sample-only fade is not lost
            scales = scales * base.scales
            beam *= base.beam_scale
            p_miss = base.p_miss if p_miss is None else p_miss
            p_false = base.p_false if p_false is None else p_false
            if base.fading_sigma_db > 0.0:
                fading_per = fading_per if sigma > 0.0 else base.fading_per
                sigma = math.hypot(sigma, base.fading_sigma_db)
            rssi = rssi if rssi is not None else base.rssi
            base = base.base
        self.base = base
        self.scales = scales
        self.scales.setflags(write=False)
        self.beam_scale = beam
        # the same bounds as the base models' constructors
        self._p_miss = _prob('p_miss', base.p_miss if p_miss is None else p_miss)
        self._p_false = _prob('p_false', base.p_false if p_false is None else p_false)
        self.fading_sigma_db = sigma
        self.fading_per = fading_per
        if rssi is not None and not isinstance(rssi, RssiModel):
            raise ValueError('rssi must be an RssiModel')
        self._rssi = rssi

    # -- what the reader is ------------------------------------------------------------------

    @property
    def rssi(self) -> RssiModel:
        """The RSSI model of :meth:`sample_with_rssi` (built from the base on first use)."""
        if self._rssi is None:
            self._rssi = rssi_model_for(self.base)
        return self._rssi

    @property
    def max_range(self) -> float:
        fade = 10.0 ** (FADE_CLIP_SIGMAS * self.fading_sigma_db / 20.0)
        return self.base.max_range * float(self.scales.max()) * fade

    def replace(self, **changes: Any) -> TruthReader:
        """A copy with some constructor arguments changed (scales given here replace)."""
        kw: dict[str, Any] = {
            'range_scale': self.scales, 'beam_scale': self.beam_scale, 'p_miss': self.p_miss,
            'p_false': self.p_false, 'fading_sigma_db': self.fading_sigma_db,
            'fading_per': self.fading_per, 'rssi': self._rssi}
        kw.update(changes)
        return TruthReader(self.base, **kw)

    def to_params(self) -> dict[str, object]:
        """Nested (not flat): rebuild with :func:`truth_from_params`, not model_from_params."""
        return {
            'model': 'truth',
            'base': self.base.to_params(),
            'range_scale': self.scales.tolist(),
            'beam_scale': self.beam_scale,
            'p_miss': self.p_miss,
            'p_false': self.p_false,
            'fading_sigma_db': self.fading_sigma_db,
            'fading_per': self.fading_per,
        }

    # -- probabilities -----------------------------------------------------------------------

    def _trivial(self) -> bool:
        return self.beam_scale == 1.0 and bool(np.all(self.scales == 1.0))

    def _bearing_for(self, j: int, bearing: np.ndarray) -> np.ndarray:
        """The bearing the base sees for antenna j: the angle off it divided by beam_scale."""
        if self.beam_scale == 1.0:
            return bearing
        a = self.plan.angles[j]
        d = np.clip(_wrap(bearing - a) / self.beam_scale, -math.pi, math.pi)
        return a + d

    def _p_inside(self, r: np.ndarray, bearing: np.ndarray) -> np.ndarray:
        if self._trivial():
            return self.base._p_inside(r, bearing)
        s = self.scales
        if self.beam_scale == 1.0 and np.all(s == s[0, 0]):
            return self.base._p_inside(r / s[0, 0], bearing)
        out = np.empty(r.shape + self.plan.shape)
        for j in range(self.plan.n_angles):
            b = self._bearing_for(j, bearing)
            col = s[:, j]
            if np.all(col == col[0]):
                out[..., :, j] = self.base._p_inside(r / col[0], b)[..., :, j]
            else:
                for i in range(self.plan.n_intensities):
                    out[..., i, j] = self.base._p_inside(r / col[i], b)[..., i, j]
        return out

    def _p_inside_each(self, r: np.ndarray, bearing: np.ndarray,
                       factor: np.ndarray) -> np.ndarray:
        """Noise-free P(found) with a per-read extra range factor (shape S + plan.shape)."""
        eff = np.broadcast_to(self.scales * factor, r.shape + self.plan.shape)
        out = np.empty(r.shape + self.plan.shape)
        for j in range(self.plan.n_angles):
            b = self._bearing_for(j, bearing)
            for i in range(self.plan.n_intensities):
                out[..., i, j] = self.base._p_inside(r / eff[..., i, j], b)[..., i, j]
        return out

    def _draw_fade_db(self, shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
        """Fade margins (dB), broadcastable to ``shape + plan.shape``."""
        n_i, n_a = self.plan.shape
        per = {'read': (n_i, n_a), 'angle': (1, n_a), 'scan': (1, 1)}[self.fading_per]
        z = np.clip(rng.standard_normal(shape + per), -FADE_CLIP_SIGMAS, FADE_CLIP_SIGMAS)
        return self.fading_sigma_db * z

    def _geometry(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        xa, ya = self._xy(x, y)
        return np.hypot(xa, ya), np.arctan2(ya, xa)

    def sample(self, x: Any, y: Any, rng: np.random.Generator) -> np.ndarray:
        """Random codes; with fading each read (angle, scan) draws its own margin."""
        return self.sample_with_rssi(x, y, rng, with_rssi=False)[0]

    def sample_with_rssi(self, x: Any, y: Any, rng: np.random.Generator,
                         with_rssi: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(codes, rssi) for tags at ``x, y``: bool and float arrays of shape S + plan.shape.

        The RSSI comes from :attr:`rssi` at the same effective geometry that decided the
        read (range over scale and fade, off-boresight angle over beam_scale), so a read
        found through a lucky fade also reports a strong one (2 X dB, both ways). NaN where
        not found. With ``with_rssi`` False the rssi array is all NaN and no noise is drawn
        (then the random stream is that of :meth:`SensorModel.sample` without fading).
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError('rng must be a numpy.random.Generator')
        r, bearing = self._geometry(x, y)
        if self.fading_sigma_db > 0.0:
            fade = 10.0 ** (self._draw_fade_db(r.shape, rng) / 20.0)
            inside = self._p_inside_each(r, bearing, fade)
        else:
            fade = np.ones((1, 1))
            inside = self._p_inside(r, bearing)
        p = self.p_false + (1.0 - self.p_miss - self.p_false) * inside
        code = rng.random(p.shape) < p
        if not with_rssi:
            return code, np.full(code.shape, np.nan)
        r_eff = r[..., None, None] / (self.scales * fade)
        off = self._off_boresight(bearing)
        off_eff = np.minimum(off / self.beam_scale, math.pi)
        return code, self.rssi.observe(self.rssi.predicted_rb(r_eff, off_eff), code, rng)

    def p_found_faded(self, x: Any, y: Any) -> np.ndarray:
        """P(found) averaged over the (clipped) fade: what sample's frequencies converge to.

        A midpoint rule over 0.05 sigma bins (error below 0.01 even at a hard edge); 161
        evaluations of the base, so for tests and plots rather than a localizer's grid.
        """
        if self.fading_sigma_db == 0.0:
            return self.p_found(x, y)
        r, bearing = self._geometry(x, y)
        acc = np.zeros(r.shape + self.plan.shape)
        for zk, wk in zip(_FADE_Z, _FADE_W, strict=True):
            f = np.full(r.shape + self.plan.shape, 10.0 ** (self.fading_sigma_db * zk / 20.0))
            acc += wk * self._p_inside_each(r, bearing, f)
        inside = acc
        return self.p_false + (1.0 - self.p_miss - self.p_false) * inside


def _prob(name: str, value: Any) -> float:
    try:
        p = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    if isinstance(value, bool) or not 0.0 <= p < 0.5:
        raise ValueError(f'{name} must be in [0, 0.5), got {value!r}')
    return p


def truth_from_params(params: dict[str, Any]) -> SensorModel:
    """Rebuild a model from ``to_params()``: a TruthReader's nested dict or a flat one."""
    if not isinstance(params, dict):
        raise ValueError(f'params must be a dict, got {type(params).__name__}')
    if params.get('model') != 'truth':
        return model_from_params(params)
    allowed = {'model', 'base', 'range_scale', 'beam_scale', 'p_miss', 'p_false',
               'fading_sigma_db', 'fading_per'}
    unknown = sorted(str(k) for k in params if k not in allowed)
    if unknown:
        raise ValueError(f'unknown truth parameter(s): {unknown}; allowed: {sorted(allowed)}')
    kw = {k: v for k, v in params.items() if k not in ('model', 'base')}
    return TruthReader(truth_from_params(params.get('base', {})), **kw)


# -- edges and the other kind of reader --------------------------------------------------------


def with_edges(model: SensorModel, edge_width: float | None = None,
               softness_db: float | None = None) -> SensorModel:
    """The model with its edges overridden: ``edge_width`` (m, 0 = hard) for a range table,
    ``softness_db`` (dB, > 0; :data:`HARD_SOFTNESS_DB` is as good as hard) for a link budget;
    a TruthReader's base is changed and its own settings kept."""
    if isinstance(model, TruthReader):
        return TruthReader(with_edges(model.base, edge_width, softness_db),
                           range_scale=model.scales, beam_scale=model.beam_scale,
                           p_miss=model.p_miss, p_false=model.p_false,
                           fading_sigma_db=model.fading_sigma_db, fading_per=model.fading_per,
                           rssi=model._rssi)
    params = model.to_params()
    if isinstance(model, RangeTableModel):
        if softness_db is not None:
            raise ValueError('a range table takes edge_width (m), not softness_db')
        if edge_width is not None:
            params['edge_width'] = edge_width
    elif isinstance(model, LinkBudgetModel):
        if edge_width is not None:
            raise ValueError('a link budget takes softness_db (dB), not edge_width')
        if softness_db is not None:
            params['softness_db'] = softness_db
    else:
        raise ValueError(f'cannot override the edges of a {type(model).__name__}')
    return model_from_params(params)


def boresight_read_ranges(model: SensorModel, level: float = 0.5) -> np.ndarray:
    """Where the noise-free P(found) of every read crosses ``level`` along its antenna's
    boresight (m), shape ``plan.shape``; bisection, to 1e-9 of max_range."""
    if not 0.0 < level < 1.0:
        raise ValueError(f'level must be in (0, 1), got {level}')
    plan = model.plan
    n_i, n_a = plan.shape
    bearing = np.broadcast_to(np.asarray(plan.angles)[None, :], plan.shape)
    ii, jj = np.indices(plan.shape)

    def inside(r: np.ndarray) -> np.ndarray:
        return model._p_inside(r, bearing)[ii, jj, ii, jj]

    lo = np.zeros(plan.shape)
    hi = np.full(plan.shape, 2.0 * model.max_range + 1.0)
    if np.any(inside(hi) >= level):
        raise ValueError('P(found) does not fall below the level within twice max_range')
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        above = inside(mid) >= level
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    return 0.5 * (lo + hi)


def nominal_read_ranges(model: SensorModel) -> np.ndarray:
    """The boresight read range of every read (m), shape ``plan.shape``, from the model's
    own parameters (a table's ranges, a link budget's :meth:`~LinkBudgetModel.read_range`,
    a TruthReader's base times its scales); :func:`boresight_read_ranges` otherwise."""
    plan = model.plan
    if isinstance(model, RangeTableModel):
        return np.repeat(np.asarray(model.ranges)[:, None], plan.n_angles, axis=1)
    if isinstance(model, LinkBudgetModel):
        r = [model.read_range(i) for i in plan.intensities_db]
        return np.repeat(np.asarray(r)[:, None], plan.n_angles, axis=1)
    if isinstance(model, TruthReader):
        return nominal_read_ranges(model.base) * model.scales
    return boresight_read_ranges(model)


def _beam_half_width(model: SensorModel, beam_drop_db: float) -> float:
    """The range-table half-width that stands for the model's beam (rad)."""
    if isinstance(model, RangeTableModel):
        return model.beam_half_width
    if isinstance(model, LinkBudgetModel):
        # G = G_peak - 12 (phi / bw)^2: down by beam_drop_db at bw sqrt(drop / 12)
        return min(model.beamwidth * math.sqrt(beam_drop_db / 12.0), math.pi)
    if isinstance(model, TruthReader):
        return min(_beam_half_width(model.base, beam_drop_db) * model.beam_scale, math.pi)
    raise ValueError(f'no beam width known for a {type(model).__name__}')


def _edge_m_per_db(ranges: np.ndarray) -> float:
    # a range factor 10^(dB/20) is ln(10)/20 r per dB at range r; the geometric mean range
    # stands for all levels (one edge width serves every level of a table)
    return math.log(10.0) / 20.0 * float(np.exp(np.mean(np.log(ranges))))


def link_budget_like(model: SensorModel, *, beam_drop_db: float = 3.0,
                     softness_db: float | None = None, **link_kwargs: Any) -> SensorModel:
    """A link-budget reader with the model's nominal read ranges (:func:`nominal_read_ranges`,
    mean over angles).

    The link budget's ranges grow 20 dB per decade of power, a table's need not: the
    transmit offset is fitted to the mean (in dB) and the rest is a per-level range scale
    (a reader whose real power steps differ from the nominal ones), so the result is a
    :class:`LinkBudgetModel` when the steps match exactly and a :class:`TruthReader` over
    one otherwise. Its beam is down ``beam_drop_db`` at the model's beam half-width; its
    softness is ``softness_db`` or the model's edge width converted at the geometric mean
    range (:data:`HARD_SOFTNESS_DB` for a hard table). ``link_kwargs`` set the other
    :class:`LinkBudgetModel` arguments (antenna and tag gains, sensitivity, frequency).
    """
    drop = _positive('beam_drop_db', beam_drop_db)
    ranges = nominal_read_ranges(model).mean(axis=1)
    half = _beam_half_width(model, drop)
    if softness_db is None:
        edge = _edge_m(model)
        softness_db = max(edge / _edge_m_per_db(ranges), HARD_SOFTNESS_DB)
    kw: dict[str, Any] = {'beamwidth': min(half * math.sqrt(12.0 / drop), 2.0 * math.pi),
                          'softness_db': softness_db, 'p_miss': model.p_miss,
                          'p_false': model.p_false, **link_kwargs}
    if 'offset_dbm' in link_kwargs:
        raise ValueError('offset_dbm is what link_budget_like fits; it cannot be given')
    probe = LinkBudgetModel(model.plan, **kw)
    # the offset that puts level i's boresight range at ranges[i]
    freq = probe.frequency_hz
    need = (20.0 * np.log10(ranges * 4.0 * math.pi * freq / SPEED_OF_LIGHT)
            - np.asarray(model.plan.intensities_db) - probe.antenna_gain_dbi
            - probe.tag_gain_dbi + probe.tag_sensitivity_dbm)
    offset = float(np.mean(need))
    link = LinkBudgetModel(model.plan, offset_dbm=offset, **kw)
    residual_db = need - offset
    if np.max(np.abs(residual_db)) < 1e-9:
        return link
    return TruthReader(link, level_scale=10.0 ** (residual_db / 20.0))


def _edge_m(model: SensorModel) -> float:
    if isinstance(model, RangeTableModel):
        return model.edge_width
    if isinstance(model, TruthReader):
        return _edge_m(model.base)
    raise ValueError(f'no edge width known for a {type(model).__name__}; give softness_db')


def range_table_like(model: SensorModel, *, beam_drop_db: float = 3.0,
                     edge_width: float | None = None) -> RangeTableModel:
    """A range table with the model's nominal read ranges (:func:`nominal_read_ranges`,
    mean over angles).

    Its half-width is where the model's beam is down ``beam_drop_db``; its edge width is
    ``edge_width`` or the link budget's softness converted at the geometric mean range.
    """
    drop = _positive('beam_drop_db', beam_drop_db)
    ranges = nominal_read_ranges(model).mean(axis=1)
    # bisection noise must not make equal ranges "shrink"
    ranges = np.maximum.accumulate(ranges)
    if edge_width is None:
        soft = _softness(model)
        edge_width = soft * _edge_m_per_db(ranges) if soft > HARD_SOFTNESS_DB else 0.0
    return RangeTableModel(model.plan, ranges=tuple(float(v) for v in ranges),
                           beam_half_width=_beam_half_width(model, drop),
                           p_miss=model.p_miss, p_false=model.p_false, edge_width=edge_width)


def _softness(model: SensorModel) -> float:
    if isinstance(model, LinkBudgetModel):
        return model.softness_db
    if isinstance(model, TruthReader):
        return _softness(model.base)
    raise ValueError(f'no softness known for a {type(model).__name__}; give edge_width')


# -- RSSI ------------------------------------------------------------------------------------


def rssi_model_for(model: SensorModel, **rssi_kwargs: Any) -> RssiModel:
    """The RSSI model that goes with a sensor model.

    A link budget is its own reverse link; a range table gets the link budget of
    :func:`link_budget_like`, whose per-level range scales s_i act on the RSSI as a
    TruthReader's scales do, as a change of the path both ways (``40 log10 s_i`` dB), so
    that a range-table belief and the truth ``link_budget_like(belief)`` predict the same
    RSSI; a TruthReader, its base's (its own scales act through the effective geometry).
    ``rssi_kwargs``: backscatter_loss_db, noise_db, offset_db.
    """
    if isinstance(model, TruthReader):
        return rssi_model_for(model.base, **rssi_kwargs)
    if isinstance(model, LinkBudgetModel):
        return RssiModel(model, **rssi_kwargs)
    like = link_budget_like(model)
    if isinstance(like, TruthReader):
        assert isinstance(like.base, LinkBudgetModel)
        offs = tuple(float(v) for v in 40.0 * np.log10(like.scales[:, 0]))
        return RssiModel(like.base, level_offsets_db=offs, **rssi_kwargs)
    assert isinstance(like, LinkBudgetModel)
    return RssiModel(like, **rssi_kwargs)


def sample_with_rssi(model: SensorModel, x: Any, y: Any, rng: np.random.Generator,
                     rssi: RssiModel | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(codes, rssi) of any model: a TruthReader's own, else ``model.sample`` and then the
    RSSI of ``rssi`` (default :func:`rssi_model_for`) for the reads found."""
    if isinstance(model, TruthReader) and rssi is None:
        return model.sample_with_rssi(x, y, rng)
    code = model.sample(x, y, rng)
    rm = rssi if rssi is not None else rssi_model_for(model)
    return code, rm.sample(x, y, code, rng)


# -- factories -------------------------------------------------------------------------------


def half_wave_dipole_scale(tilt: Any) -> np.ndarray:
    """Read-range factor of a half-wave dipole tag tilted ``tilt`` rad from broadside.

    The field pattern is ``cos(pi/2 cos theta) / sin theta`` (theta from the dipole's axis;
    Balanis, "Antenna Theory"); a forward-link-limited read range goes with the square root
    of the tag's gain (the read-range equation of Rao, Nikitin & Lam 2005 and Nikitin & Rao
    2006), i.e. with the field pattern itself. 1 at broadside, 0 along the axis.
    """
    t = np.abs(np.asarray(tilt, dtype=float))
    theta = np.clip(0.5 * math.pi - t, 1e-12, None)
    return np.cos(0.5 * math.pi * np.cos(theta)) / np.sin(theta)


@dataclass(frozen=True)
class Fixed:
    """The same truth every run."""

    model: SensorModel

    def __call__(self, rng: np.random.Generator) -> SensorModel:
        return self.model


PER_TAG_DISTRIBUTIONS = ('lognormal', 'uniform', 'dipole')


@dataclass(frozen=True)
class PerTagScale:
    """Per run, ``truth`` with every read range times a random scale (one tag's orientation
    or type).

    ``lognormal``: ``10^(N(0, sigma_db)/20)`` (a margin of sigma_db dB; median 1);
    ``uniform``: U[low, high]; ``dipole``: :func:`half_wave_dipole_scale` of a tilt
    U[-max_tilt, max_tilt] from broadside, divided by its median (the dipole factor at
    max_tilt / 2) when ``normalise``, so half the tags reach further than the belief.
    """

    truth: SensorModel
    distribution: str = 'lognormal'
    sigma_db: float = 2.0
    low: float = 0.8
    high: float = 1.2
    max_tilt: float = math.radians(45.0)
    normalise: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.truth, SensorModel):
            raise ValueError('truth must be a SensorModel')
        if self.distribution not in PER_TAG_DISTRIBUTIONS:
            raise ValueError(f'distribution must be one of {PER_TAG_DISTRIBUTIONS}, '
                             f'got {self.distribution!r}')
        if not (math.isfinite(self.sigma_db) and self.sigma_db >= 0.0):
            raise ValueError(f'sigma_db must be >= 0, got {self.sigma_db}')
        if not (0.0 < self.low <= self.high and math.isfinite(self.high)):
            raise ValueError(f'need 0 < low <= high, got {self.low}, {self.high}')
        if not 0.0 <= self.max_tilt < 0.5 * math.pi:
            raise ValueError(f'max_tilt must be in [0, pi/2) rad, got {self.max_tilt}')

    def draw_scale(self, rng: np.random.Generator) -> float:
        """One tag's range scale (consumes one draw of ``rng``)."""
        if self.distribution == 'lognormal':
            return float(10.0 ** (self.sigma_db * rng.standard_normal() / 20.0))
        u = float(rng.random())
        if self.distribution == 'uniform':
            return self.low + (self.high - self.low) * u
        s = float(half_wave_dipole_scale((2.0 * u - 1.0) * self.max_tilt))
        if self.normalise:
            s /= float(half_wave_dipole_scale(0.5 * self.max_tilt))
        return s

    def __call__(self, rng: np.random.Generator) -> SensorModel:
        return TruthReader(self.truth, range_scale=self.draw_scale(rng))


@dataclass(frozen=True)
class Realistic:
    """A real deployment against the localizer's ``belief`` (a factory: one draw per run).

    The truth is a *link-budget* reader (soft edges of ``softness_db``, 1 dB, the project's
    :class:`LinkBudgetModel` default) with the belief's boresight read ranges
    (:func:`link_budget_like`; a link-budget belief is kept with its softness overridden),
    and then, per run:

    * tag orientation: a half-wave dipole tag tilted U[-max_tilt, max_tilt] from broadside
      (:func:`half_wave_dipole_scale`: pattern from Balanis, read range proportional to the
      field pattern from the read-range equation in Rao, Nikitin & Lam 2005 / Nikitin & Rao
      2006, "Performance limitations of passive UHF RFID systems", IEEE AP-S, who name tag
      orientation among the main limits of the read range). max_tilt 45 deg is a judgement
      (a tag stuck on an object by hand, roughly facing the aisle) and gives factors 0.63 to
      1; divided by the median (0.89) because the belief is calibrated on typical tags: 0.70
      to 1.12 (the circularly polarised reader antenna of such modules makes rotation about
      the line of sight cost a constant 3 dB, so only the tilt matters);
    * tag-to-tag spread (chip sensitivity, the material the tag sits on): a log-normal
      margin of ``tag_sigma_db`` = 1 dB (judgement);
    * the reader's real power steps: ``level_sigma_db`` = 0.5 dB per intensity (judgement;
      the M100 takes its power in 0.01 dBm steps up to its rated 26 dBm, so the command is
      exact, the error is the amplifier's, which its datasheet does not state);
    * each antenna angle's surroundings (floor, walls, the robot itself): a log-normal
      margin of ``angle_sigma_db`` = 1 dB per angle (judgement);
    * the beam: width times a log-normal factor of ``beam_sigma`` = 5 % (judgement);
    * multipath fading: N(0, ``fading_sigma_db`` = 2 dB) per read. Griffin & Durgin 2009
      ("Complete link budgets for backscatter-radio and RFID systems") show that small-scale
      fading enters both links of a backscatter budget and needs its own margin; 2 dB is a
      judgement for a line-of-sight room, and per read because the reader hops channels
      between reads (FCC 902-928 MHz hopping), which decorrelates the fades;
    * ``p_miss`` 5 % (as the benchmark preset; lost inventory rounds) and ``p_false`` 1 %
      (a reflection answering outside the beam), both judgements.
    """

    belief: SensorModel
    softness_db: float = 1.0
    max_tilt: float = math.radians(45.0)
    tag_sigma_db: float = 1.0
    level_sigma_db: float = 0.5
    angle_sigma_db: float = 1.0
    beam_sigma: float = 0.05
    fading_sigma_db: float = 2.0
    p_miss: float = 0.05
    p_false: float = 0.01
    _base: SensorModel = field(init=False, repr=False, compare=False)
    _ranges: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.belief, SensorModel):
            raise ValueError('belief must be a SensorModel')
        for name in ('tag_sigma_db', 'level_sigma_db', 'angle_sigma_db', 'beam_sigma'):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 20.0):
                raise ValueError(f'{name} must be in [0, 20], got {v}')
        if isinstance(self.belief, LinkBudgetModel):
            base = with_edges(self.belief, softness_db=self.softness_db)
        else:
            base = link_budget_like(self.belief, softness_db=self.softness_db)
        base = TruthReader(base, p_miss=self.p_miss, p_false=self.p_false,
                           fading_sigma_db=self.fading_sigma_db, fading_per='read')
        object.__setattr__(self, '_base', base)
        object.__setattr__(self, '_ranges', nominal_read_ranges(base).mean(axis=1))
        PerTagScale(base, 'dipole', max_tilt=self.max_tilt)  # validates max_tilt

    @property
    def base(self) -> SensorModel:
        """The per-run-constant part: the link-budget reader with misses, false reads, fade."""
        return self._base

    def __call__(self, rng: np.random.Generator) -> SensorModel:
        n_i, n_a = self.belief.plan.shape
        tag = PerTagScale(self._base, 'dipole', max_tilt=self.max_tilt).draw_scale(rng)
        tag *= 10.0 ** (self.tag_sigma_db * rng.standard_normal() / 20.0)
        level = 10.0 ** (self.level_sigma_db * rng.standard_normal(n_i) / 20.0)
        angle = 10.0 ** (self.angle_sigma_db * rng.standard_normal(n_a) / 20.0)
        beam = float(np.exp(self.beam_sigma * rng.standard_normal()))
        # keep the read ranges growing with power whatever the level draws
        ranges = self._ranges
        grown = np.maximum.accumulate(ranges * tag * level)
        return TruthReader(self._base, level_scale=grown / ranges, angle_scale=angle,
                           beam_scale=beam)


def realistic(belief: SensorModel, **kwargs: Any) -> Realistic:
    """The ``realistic`` preset's factory for a belief (keyword arguments: Realistic's)."""
    return Realistic(belief, **kwargs)
