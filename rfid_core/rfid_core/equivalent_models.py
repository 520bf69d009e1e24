"""A model seen at another geometry, and the other kind of model with the same read ranges.

:class:`ScaledModel` is a :class:`~rfid_core.sensor_model.SensorModel` built on a base model:
the base seen at an *effective geometry*,

* every read range times a scale (``range_scale`` times ``level_scale[i]`` times
  ``angle_scale[j]``: P(found) of read (i, j) at range r is the base's at r / scale),
* every beam's width times ``beam_scale`` (the base's P(found) at off-boresight angle
  ``phi / beam_scale``),
* its own ``p_miss`` / ``p_false`` (None keeps the base's).

The belief uses it for a reader whose power steps differ from the link budget's and for a
range scale; the simulated readers of ``rfid_sim.truth_readers`` build their fading on it.

Conversions: :func:`nominal_read_ranges` and :func:`boresight_read_ranges` (where each read
reaches), :func:`with_edges` (the edges overridden), :func:`link_budget_like` and
:func:`range_table_like` ("the other kind of reader with the same boresight read ranges"),
and :func:`rssi_model_for`, the RSSI model that goes with a sensor model.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import Any

import numpy as np

from rfid_core.rssi import RssiModel
from rfid_core.sensor_model import (
    LinkBudgetModel,
    model_from_params,
    RangeTableModel,
    SensorModel,
    SPEED_OF_LIGHT,
)

# The softness of a link budget standing for a hard-edged table (0.05 dB: P(found) falls from
# 0.99 to 0.01 within +-3 % of the read range)
HARD_SOFTNESS_DB = 0.05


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


class ScaledModel(SensorModel):
    """A base model seen at an effective geometry (see the module docstring).

    ``range_scale``: a number or a ``plan.shape`` array (per read); ``level_scale``: one per
    intensity; ``angle_scale``: one per antenna angle (all multiply). A ScaledModel base is
    merged, not nested. With every setting at its default the model *is* its base: p_found
    and sample are bit-identical.
    """

    def __init__(self, base: SensorModel, range_scale: Any = 1.0,
                 level_scale: Sequence[float] | None = None,
                 angle_scale: Sequence[float] | None = None, beam_scale: float = 1.0,
                 p_miss: float | None = None, p_false: float | None = None) -> None:
        if not isinstance(base, SensorModel):
            raise ValueError('base must be a SensorModel')
        if isinstance(base, ScaledModel) and type(base) is not ScaledModel \
                and type(self) is ScaledModel:
            # a subclass samples in ways a plain view would not keep
            raise ValueError(f'scale a {type(base).__name__} with its own replace()')
        self.plan = base.plan
        n_i, n_a = self.plan.shape
        scales = _scale_array('range_scale', range_scale, self.plan.shape)
        if level_scale is not None:
            scales = scales * _scale_array('level_scale', level_scale, (n_i,))[:, None]
        if angle_scale is not None:
            scales = scales * _scale_array('angle_scale', angle_scale, (n_a,))[None, :]
        beam = _positive('beam_scale', beam_scale)
        if isinstance(base, ScaledModel):
            scales = scales * base.scales
            beam *= base.beam_scale
            p_miss = base.p_miss if p_miss is None else p_miss
            p_false = base.p_false if p_false is None else p_false
            base = base.base
        self.base = base
        self.scales = scales
        self.scales.setflags(write=False)
        self.beam_scale = beam
        # the same bounds as the base models' constructors
        self._p_miss = _prob('p_miss', base.p_miss if p_miss is None else p_miss)
        self._p_false = _prob('p_false', base.p_false if p_false is None else p_false)

    @property
    def max_range(self) -> float:
        return self.base.max_range * float(self.scales.max())

    def _settings(self) -> dict[str, Any]:
        """The constructor arguments that rebuild this model on its base."""
        return {'range_scale': self.scales, 'beam_scale': self.beam_scale,
                'p_miss': self.p_miss, 'p_false': self.p_false}

    def replace(self, **changes: Any) -> ScaledModel:
        """A copy with some constructor arguments changed (scales given here replace)."""
        return type(self)(self.base, **{**self._settings(), **changes})

    def on_base(self, base: SensorModel) -> ScaledModel:
        """The same view of another base."""
        return type(self)(base, **self._settings())

    def to_params(self) -> dict[str, object]:
        """Nested (not flat): a model of the base's kind cannot carry per-read scales."""
        return {'model': 'scaled', 'base': self.base.to_params(),
                'range_scale': self.scales.tolist(), 'beam_scale': self.beam_scale,
                'p_miss': self.p_miss, 'p_false': self.p_false}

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


def _prob(name: str, value: Any) -> float:
    try:
        p = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    if isinstance(value, bool) or not 0.0 <= p < 0.5:
        raise ValueError(f'{name} must be in [0, 0.5), got {value!r}')
    return p


# -- edges and the other kind of reader --------------------------------------------------------


def with_edges(model: SensorModel, edge_width: float | None = None,
               softness_db: float | None = None) -> SensorModel:
    """The model with its edges overridden: ``edge_width`` (m, 0 = hard) for a range table,
    ``softness_db`` (dB, > 0; :data:`HARD_SOFTNESS_DB` is as good as hard) for a link budget;
    a ScaledModel's base is changed and its own settings kept."""
    if isinstance(model, ScaledModel):
        return model.on_base(with_edges(model.base, edge_width, softness_db))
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
    a ScaledModel's base times its scales); :func:`boresight_read_ranges` otherwise."""
    plan = model.plan
    if isinstance(model, RangeTableModel):
        return np.repeat(np.asarray(model.ranges)[:, None], plan.n_angles, axis=1)
    if isinstance(model, LinkBudgetModel):
        r = [model.read_range(i) for i in plan.intensities_db]
        return np.repeat(np.asarray(r)[:, None], plan.n_angles, axis=1)
    if isinstance(model, ScaledModel):
        return nominal_read_ranges(model.base) * model.scales
    return boresight_read_ranges(model)


def _beam_half_width(model: SensorModel, beam_drop_db: float) -> float:
    """The range-table half-width that stands for the model's beam (rad)."""
    if isinstance(model, RangeTableModel):
        return model.beam_half_width
    if isinstance(model, LinkBudgetModel):
        # G = G_peak - 12 (phi / bw)^2: down by beam_drop_db at bw sqrt(drop / 12)
        return min(model.beamwidth * math.sqrt(beam_drop_db / 12.0), math.pi)
    if isinstance(model, ScaledModel):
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
    :class:`LinkBudgetModel` when the steps match exactly and a :class:`ScaledModel` over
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
    return ScaledModel(link, level_scale=10.0 ** (residual_db / 20.0))


def _edge_m(model: SensorModel) -> float:
    if isinstance(model, RangeTableModel):
        return model.edge_width
    if isinstance(model, ScaledModel):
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
    if isinstance(model, ScaledModel):
        return _softness(model.base)
    raise ValueError(f'no softness known for a {type(model).__name__}; give edge_width')


# -- RSSI ------------------------------------------------------------------------------------


def rssi_model_for(model: SensorModel, **rssi_kwargs: Any) -> RssiModel:
    """The RSSI model that goes with a sensor model.

    A link budget is its own reverse link; a range table gets the link budget of
    :func:`link_budget_like`, whose per-level range scales s_i act on the RSSI as a
    ScaledModel's scales do, as a change of the path both ways (``40 log10 s_i`` dB), so
    that a range-table belief and the truth ``link_budget_like(belief)`` predict the same
    RSSI; a ScaledModel, its base's (its own scales act through the effective geometry).
    ``rssi_kwargs``: backscatter_loss_db, noise_db, offset_db.
    """
    if isinstance(model, ScaledModel):
        return rssi_model_for(model.base, **rssi_kwargs)
    if isinstance(model, LinkBudgetModel):
        return RssiModel(model, **rssi_kwargs)
    like = link_budget_like(model)
    if isinstance(like, ScaledModel):
        assert isinstance(like.base, LinkBudgetModel)
        offs = tuple(float(v) for v in 40.0 * np.log10(like.scales[:, 0]))
        return RssiModel(like.base, level_offsets_db=offs, **rssi_kwargs)
    assert isinstance(like, LinkBudgetModel)
    return RssiModel(like, **rssi_kwargs)
