"""Settings dataclasses that say what each field means and may hold, and check it (ROS-free).

A settings class declares its fields with :func:`setting`: the default, a description for
people and the values it may take (a closed range ``lo``..``hi``, optionally open at the
low end with ``lo_open``, or ``choices``). :func:`validate` checks an instance against those
declarations (finite numbers, integers, bools, sequences of numbers, strings, ranges,
choices) and raises ValueError with the reason; the class adds its cross-field checks after
it. This is the one place such checks are written: node parameter declarations are derived
from the same metadata (``rfid_ros.settings_params``), so a value a node accepts is a value
the dataclass accepts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, Field, field, fields, MISSING
import math
import numbers
from typing import Any

KEY = 'setting'


@dataclass(frozen=True)
class Spec:
    """What one field means and the values it may take."""

    description: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple[str, ...] | None = None
    # Parameter only, never changed at runtime (e.g. a QoS lease).
    read_only: bool = False
    # A sequence that may be empty (else at least one element is needed).
    may_be_empty: bool = False


def setting(default: Any, description: str, lo: float | None = None, hi: float | None = None,
            *, lo_open: bool = False, choices: Sequence[str] | None = None,
            read_only: bool = False, may_be_empty: bool = False) -> Any:
    """A dataclass field with its description and range (see :class:`Spec`)."""
    spec = Spec(description, lo, hi, lo_open, tuple(choices) if choices else None, read_only,
                may_be_empty)
    return field(default=default, metadata={KEY: spec})


def spec_of(f: Field) -> Spec | None:
    """The :class:`Spec` of a dataclass field, None for a field declared without one."""
    return f.metadata.get(KEY)


def specs(cls_or_obj: Any) -> list[tuple[Field, Spec]]:
    """The fields of a settings dataclass that carry a :class:`Spec`, in declaration order."""
    return [(f, s) for f in fields(cls_or_obj) if (s := spec_of(f)) is not None]


def default_of(f: Field) -> Any:
    """A field's default value."""
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    raise ValueError(f'{f.name} has no default')


def real(name: str, value: object) -> float:
    """``value`` as a finite float; ValueError for bools, non-numbers, NaN and inf."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f'{name} must be a real number, got {value!r}')
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return out


def in_range(name: str, value: float, lo: float | None = None, hi: float | None = None,
             lo_open: bool = False) -> None:
    """ValueError unless ``lo <= value <= hi`` (``lo < value`` with ``lo_open``)."""
    if lo is not None and (value <= lo if lo_open else value < lo):
        raise ValueError(f'{name} must be {">" if lo_open else ">="} {lo:g}, got {value:g}')
    if hi is not None and value > hi:
        raise ValueError(f'{name} must be <= {hi:g}, got {value:g}')


def reals(name: str, value: object, may_be_empty: bool = False) -> tuple[float, ...]:
    """A sequence of finite numbers as a tuple; ValueError for anything else."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ValueError(f'{name} must be a sequence of numbers, got {value!r}')
    out = tuple(real(f'{name}[{i}]', v) for i, v in enumerate(value))
    if not out and not may_be_empty:
        raise ValueError(f'{name} must not be empty')
    return out


def check_value(name: str, value: Any, default: Any, spec: Spec) -> None:
    """ValueError unless ``value`` has ``default``'s kind and lies in ``spec``'s range."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ValueError(f'{name} must be a bool, got {value!r}')
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise ValueError(f'{name} must be a string, got {value!r}')
        if spec.choices is not None and value not in spec.choices:
            raise ValueError(f'{name} must be one of {", ".join(spec.choices)}, got {value!r}')
    elif isinstance(default, numbers.Integral):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ValueError(f'{name} must be an integer, got {value!r}')
        in_range(name, float(value), spec.lo, spec.hi, spec.lo_open)
    elif isinstance(default, numbers.Real):
        in_range(name, real(name, value), spec.lo, spec.hi, spec.lo_open)
    elif isinstance(default, (tuple, list)):
        if default and isinstance(default[0], str):
            if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or not all(
                    isinstance(v, str) for v in value):
                raise ValueError(f'{name} must be a sequence of strings, got {value!r}')
            if not value and not spec.may_be_empty:
                raise ValueError(f'{name} must not be empty')
            return
        for i, v in enumerate(reals(name, value, spec.may_be_empty)):
            in_range(f'{name}[{i}]', v, spec.lo, spec.hi, spec.lo_open)


def validate(obj: Any) -> None:
    """Check every declared field of the dataclass instance ``obj`` (ValueError, the first)."""
    for f, spec in specs(obj):
        check_value(f.name, getattr(obj, f.name), default_of(f), spec)


def freeze_sequences(obj: Any) -> None:
    """Store list fields of a frozen dataclass as tuples, so that it stays hashable."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, list):
            object.__setattr__(obj, f.name, tuple(value))
