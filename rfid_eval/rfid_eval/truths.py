"""The evaluator's truth readers: specs for the command line and per-run factories.

A truth is the reader the simulation reads with; the localizer keeps its own *belief*. A spec
is a ``+``-joined list of terms applied left to right, starting from the *nominal reader*
(the belief's read ranges and beams, hard edges, the scenario's p_miss / p_false):

========================  =====================================================================
``nominal``               the nominal reader itself (only on its own)
``scale:S``               every read range times S (0.1 to 10): ``scale:0.8`` is 20 % shorter
``per-tag:SIGMA_DB``      per run, every read range times a log-normal scale of SIGMA_DB dB
                          (tag type, the material it is on; 0 to 20)
``dipole:MAX_TILT_DEG``   per run, a dipole tag tilted up to MAX_TILT_DEG from broadside
                          (0 to 89; normalised to the median tag)
``soft:EDGE``             a range table's edges this wide (m, 0 = hard; 0 to 10)
``softness:DB``           a link budget's edge softness (dB, > 0 to 100)
``beam:S``                every beam's width times S (0.1 to 10)
``link-budget``           the other kind of reader: a link budget with the same boresight
                          read ranges (:func:`rfid_core.equivalent_models.link_budget_like`)
``fade:SIGMA_DB``         multipath fading of SIGMA_DB dB per read (0 to 20)
``miss:P`` ``false:P``    the truth's own miss / false-read probability, [0, 0.5)
``realistic``             :class:`rfid_sim.truth_readers.Realistic` over the reader so far
                          (first: over the belief); per run
``physical-careful``      a reader written from the link budget, not from the belief
``physical-typical``      (:mod:`rfid_sim.physical_reader`: a careful site, a typical room, a
``physical-cluttered``    cluttered one); drawn per run; only on its own, without mismatch
========================  =====================================================================

E.g. ``realistic+scale:0.8`` is a realistic deployment whose reader falls 20 % short,
``link-budget+softness:2+beam:1.2`` a physically different reader with wider beams.

:func:`truth_factory` turns a spec (or a :class:`~rfid_core.sensor_model.SensorModel`, or any
``TruthFactory``) into a factory called once per run with a generator of its own. Everything
here is a frozen dataclass of numbers and models: it pickles into a process pool.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from rfid_core.equivalent_models import link_budget_like, ScaledModel, with_edges
from rfid_core.sensor_model import SensorModel
from rfid_sim.physical_reader import FAMILIES, family, PhysicalFamily
from rfid_sim.truth_readers import Fixed, PerTagScale, Realistic, TruthFactory, TruthReader

NOMINAL = 'nominal'
REALISTIC = 'realistic'
# The physical readers' specs: 'physical-' and a preset of rfid_sim.physical_reader.FAMILIES
PHYSICAL_PREFIX = 'physical-'
PHYSICAL = tuple(PHYSICAL_PREFIX + n for n in FAMILIES)

# name -> (takes a value, lowest, highest, highest is exclusive, what the value is)
_TERMS: dict[str, tuple[bool, float, float, bool, str]] = {
    'scale': (True, 0.1, 10.0, False, 'a range scale'),
    'per-tag': (True, 0.0, 20.0, False, 'a per-tag range spread (dB)'),
    'dipole': (True, 0.0, 89.0, False, 'a maximum tag tilt (deg)'),
    'soft': (True, 0.0, 10.0, False, 'an edge width (m)'),
    'softness': (True, 0.0, 100.0, False, 'an edge softness (dB, > 0)'),
    'beam': (True, 0.1, 10.0, False, 'a beam width scale'),
    'link-budget': (False, 0.0, 0.0, False, ''),
    'fade': (True, 0.0, 20.0, False, 'a fading sigma (dB)'),
    'miss': (True, 0.0, 0.5, True, 'a miss probability'),
    'false': (True, 0.0, 0.5, True, 'a false-read probability'),
    REALISTIC: (False, 0.0, 0.0, False, ''),
}
# Terms drawn anew every run.
_PER_RUN = ('per-tag', 'dipole', REALISTIC)
TERMS = (NOMINAL, *_TERMS, *PHYSICAL)


@dataclass(frozen=True)
class Term:
    """One term of a spec: a name of :data:`TERMS` and its value (NaN for none)."""

    name: str
    value: float = math.nan

    @property
    def per_run(self) -> bool:
        return self.name in _PER_RUN

    def apply(self, model: SensorModel, rng: np.random.Generator | None) -> SensorModel:
        """The reader after this term (``rng``: the run's truth generator, per-run terms)."""
        v = self.value
        if self.name == 'scale':
            return TruthReader(model, range_scale=v)
        if self.name == 'beam':
            return TruthReader(model, beam_scale=v)
        if self.name == 'fade':
            return TruthReader(model, fading_sigma_db=v)
        if self.name == 'miss':
            return TruthReader(model, p_miss=v)
        if self.name == 'false':
            return TruthReader(model, p_false=v)
        if self.name == 'soft':
            return with_edges(model, edge_width=v)
        if self.name == 'softness':
            return with_edges(model, softness_db=v)
        if self.name == 'link-budget':
            like = link_budget_like(model)
            # a per-level scale samples its RSSI at the effective geometry, as a reader's does
            return TruthReader(like) if isinstance(like, ScaledModel) else like
        if rng is None:
            raise ValueError(f'{self.name} is drawn per run and needs a generator')
        if self.name == 'per-tag':
            return PerTagScale(model, 'lognormal', sigma_db=v)(rng)
        if self.name == 'dipole':
            return PerTagScale(model, 'dipole', max_tilt=math.radians(v))(rng)
        if self.name == REALISTIC:
            return Realistic(model)(rng)
        raise ValueError(f'unknown truth term {self.name!r}')


def parse_truth(spec: str) -> tuple[Term, ...]:
    """The terms of a spec (see the module docstring); ValueError with the reason.

    ``nominal`` is the empty tuple.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f'a truth spec must be a non-empty string, got {spec!r}')
    words = [w.strip() for w in spec.split('+')]
    if words == [NOMINAL]:
        return ()
    if any(w in PHYSICAL for w in words):
        if len(words) != 1:
            raise ValueError(f'a physical reader stands on its own, got {spec!r}')
        return (Term(words[0]),)
    terms = []
    for word in words:
        name, sep, text = word.partition(':')
        if name == NOMINAL:
            raise ValueError("'nominal' stands on its own; leave it out of a combination")
        if name not in _TERMS:
            raise ValueError(f'unknown truth term {name!r} in {spec!r}; known: '
                             f'{", ".join(TERMS)}')
        takes, lo, hi, open_hi, what = _TERMS[name]
        if not takes:
            if sep:
                raise ValueError(f'{name} takes no value, got {word!r}')
            terms.append(Term(name))
            continue
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f'{name} needs {what}: {name}:VALUE, got {word!r}') from None
        bad_hi = value >= hi if open_hi else value > hi
        bad_lo = value <= lo if name == 'softness' else value < lo
        if not math.isfinite(value) or bad_lo or bad_hi:
            raise ValueError(f'{name}: {what} must be in {"(" if name == "softness" else "["}'
                             f'{lo:g}, {hi:g}{")" if open_hi else "]"}, got {text!r}')
        terms.append(Term(name, value))
    return tuple(terms)


@dataclass(frozen=True)
class Chain:
    """A factory: ``start``'s reader of the run, then ``terms`` (per-run ones draw from the
    run's generator, in order)."""

    start: TruthFactory
    terms: tuple[Term, ...] = ()

    def __call__(self, rng: np.random.Generator) -> SensorModel:
        model = self.start(rng)
        for term in self.terms:
            model = term.apply(model, rng)
        return model


def truth_factory(truth: str | SensorModel | Callable[[np.random.Generator], SensorModel],
                  reader: SensorModel, belief: SensorModel,
                  range_scale: float = 1.0) -> TruthFactory:
    """The per-run factory of a truth: a spec over the nominal ``reader`` (``realistic``
    first: over the ``belief``), a fixed model, or a factory as it is; then every read range
    times ``range_scale`` (the scenario's mismatch) unless it is 1. ValueError with the reason.

    Leading terms that are not drawn per run are applied once here, so a spec without
    per-run terms is a :class:`~rfid_sim.truth_readers.Fixed` model.
    """
    scale = float(range_scale)
    if not (math.isfinite(scale) and scale > 0.0):
        raise ValueError(f'the range scale (1 + mismatch) must be > 0, got {range_scale!r}')
    tail = (Term('scale', scale),) if scale != 1.0 else ()
    if isinstance(truth, str) and truth.strip() in PHYSICAL:
        if tail:
            raise ValueError(f'{truth} takes no model mismatch (its ranges are its own)')
        return physical_factory(truth.strip(), reader)
    if isinstance(truth, str):
        terms = parse_truth(truth) + tail
        if terms and terms[0].name == REALISTIC:
            start: TruthFactory = Realistic(belief)
            terms = terms[1:]
        else:
            model = reader
            while terms and not terms[0].per_run:
                model = terms[0].apply(model, None)
                terms = terms[1:]
            if terms and terms[0].name == REALISTIC:
                start, terms = Realistic(model), terms[1:]
            else:
                start = Fixed(model)
        return Chain(start, terms) if terms else start
    if isinstance(truth, SensorModel):
        return Fixed(tail[0].apply(truth, None)) if tail else Fixed(truth)
    if callable(truth):
        return Chain(truth, tail) if tail else truth
    raise ValueError(f'a truth must be a spec, a SensorModel or a factory, got {truth!r}')


def physical_factory(spec: str, reader: SensorModel) -> PhysicalFamily:
    """The physical reader family of a spec of :data:`PHYSICAL`, scanning ``reader``'s plan
    (its levels at the robot file's transmit power)."""
    if spec not in PHYSICAL:
        raise ValueError(f'not a physical reader: {spec!r}; known: {", ".join(PHYSICAL)}')
    return family(spec[len(PHYSICAL_PREFIX):], reader.plan)


def describe(truth: Any) -> Any:
    """A JSON-able description of a scenario's truth (a spec as it is)."""
    if isinstance(truth, str):
        return truth
    if isinstance(truth, SensorModel):
        return truth.to_params()
    return repr(truth)
