"""Declare parameters from one table, with descriptors, ranges and cross-field checks."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter


@dataclass(frozen=True)
class Param:
    """One parameter: its default, what it means, and the values it may take."""

    name: str
    default: Any
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        """The ParameterDescriptor rclpy enforces and `ros2 param describe` shows."""
        d = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.choices:
            d.additional_constraints = 'one of: ' + ', '.join(self.choices)
        scalar = self.default if not isinstance(self.default, (list, tuple)) else None
        if isinstance(scalar, bool) or (self.min is None and self.max is None):
            return d
        lo = -math.inf if self.min is None else self.min
        hi = math.inf if self.max is None else self.max
        if isinstance(scalar, int):
            d.integer_range = [IntegerRange(from_value=int(max(lo, -2**63)),
                                            to_value=int(min(hi, 2**63 - 1)), step=0)]
        elif isinstance(scalar, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi), step=0.0)]
        else:
            d.additional_constraints = (d.additional_constraints + f' elements in [{lo}, {hi}]'
                                        ).strip()
        return d

    def check(self, value: Any) -> str | None:
        """Why ``value`` is refused, or None. Covers what descriptors cannot express."""
        values = value if isinstance(value, (list, tuple)) else [value]
        if isinstance(self.default, (list, tuple)) and len(values) == 0:
            return f'{self.name} must not be empty'
        for v in values:
            if isinstance(v, float) and not math.isfinite(v):
                return f'{self.name} must be finite, got {v}'
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                if self.min is not None and v < self.min:
                    return f'{self.name} must be >= {self.min}, got {v}'
                if self.max is not None and v > self.max:
                    return f'{self.name} must be <= {self.max}, got {v}'
        if self.choices is not None and value not in self.choices:
            return f'{self.name} must be one of {", ".join(self.choices)}, got {value!r}'
        return None


class ParameterError(ValueError):
    """A parameter value the node refuses to start with."""


class Parameters:
    """Declared parameters of a node, kept valid: bad values are refused with the reason.

    ``cross_check`` sees the whole candidate set of values and returns a reason to refuse
    it (e.g. intensities not ascending) or None. ``on_change`` runs after an accepted set.
    """

    def __init__(self, node: Node, specs: Sequence[Param],
                 cross_check: Callable[[Mapping[str, Any]], str | None] | None = None,
                 on_change: Callable[[Mapping[str, Any]], None] | None = None) -> None:
        self._node = node
        self._specs = {s.name: s for s in specs}
        self._cross_check = cross_check
        self._on_change = on_change
        self.values: dict[str, Any] = {}
        for spec in specs:
            default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
            try:
                value = node.declare_parameter(spec.name, default, spec.descriptor()).value
            except (ParameterException, TypeError, ValueError) as err:
                raise ParameterError(f'{spec.name}: {err}') from None
            reason = spec.check(value)
            if reason:
                raise ParameterError(reason)
            self.values[spec.name] = value
        reason = cross_check(self.values) if cross_check else None
        if reason:
            raise ParameterError(reason)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def _candidate(self, params: Sequence[Parameter]) -> tuple[dict[str, Any], str | None]:
        candidate = dict(self.values)
        for p in params:
            spec = self._specs.get(p.name)
            if spec is None:
                continue
            reason = spec.check(p.value)
            if reason:
                return candidate, reason
            candidate[p.name] = p.value
        reason = self._cross_check(candidate) if self._cross_check else None
        return candidate, reason

    def _on_set(self, params: Sequence[Parameter]) -> SetParametersResult:
        _, reason = self._candidate(params)
        if reason:
            self._node.get_logger().warn(f'refused parameter change: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _post_set(self, params: Sequence[Parameter]) -> None:
        candidate, _ = self._candidate(params)
        self.values = candidate
        if self._on_change:
            self._on_change(self.values)
