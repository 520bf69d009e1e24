"""Node parameters derived from settings dataclasses (:mod:`rfid_core.settings`).

:func:`params_of` turns the fields of a settings dataclass into :class:`rfid_ros.params.Param`
declarations (name, default, description, range, choices), optionally under a prefix
(``search.leg``); :func:`build` makes the dataclass back from a node's parameter values. The
dataclass is the one source: a node states no default, range or description of its own.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

from rfid_core.settings import default_of, specs
from rfid_ros.params import Param

T = TypeVar('T')


@dataclass(frozen=True)
class SettingParam(Param):
    """A Param whose sequence may be empty (``may_be_empty``): an unset or empty list given
    on the command line (``name:=[]`` arrives unset) then means none."""

    may_be_empty: bool = False

    def check(self, value: Any) -> str | None:
        if self.may_be_empty and (value is None or (isinstance(value, (list, tuple))
                                                    and not value)):
            return None
        if value is None:
            return f'{self.name} must be set'
        return super().check(value)


def params_of(cls: type, prefix: str = '', exclude: Collection[str] = ()) -> list[Param]:
    """The Param declarations of the fields of ``cls`` (except ``exclude``)."""
    out: list[Param] = []
    for f, spec in specs(cls):
        if f.name in exclude:
            continue
        lo = spec.lo
        if spec.lo_open and lo is not None:
            # A descriptor range is closed; the open end is checked by the dataclass.
            lo = None
        out.append(SettingParam(prefix + f.name, default_of(f), spec.description, lo, spec.hi,
                                spec.choices, spec.read_only, spec.may_be_empty))
    return out


def build(cls: type[T], values: Mapping[str, Any], prefix: str = '',
          exclude: Collection[str] = ()) -> T:
    """``cls`` from parameter values (sequences as tuples; unset, empty ones as ``()``).

    Raises ValueError (the dataclass's reason) for values it refuses.
    """
    kwargs: dict[str, Any] = {}
    for f, spec in specs(cls):
        if f.name in exclude:
            continue
        value = values[prefix + f.name]
        if value is None and spec.may_be_empty:
            value = ()
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[f.name] = value
    return cls(**kwargs)
