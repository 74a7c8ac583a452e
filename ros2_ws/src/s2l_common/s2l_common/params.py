"""Node parameters as one typed, documented, validated schema (after generate_parameter_library).

A node lists its parameters once, as `Param`s in a `ParamSchema`; the schema then
- declares them on the node with descriptors (description, type, ranges, read-only),
- validates the start-up values and refuses to start with a message that names the parameter
  and the allowed values (`ParameterError`),
- validates later `ros2 param set` requests in an on-set callback and rejects bad ones,
- renders a Markdown table for the docs.
The validation itself is ROS-free (`ParamSchema.check`), so it is unit-testable without rclpy.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any


class ParameterError(ValueError):
    """An invalid parameter value; the message names the parameter and what is allowed."""


@dataclass(frozen=True)
class Param:
    """One node parameter: name, default (its type is the parameter's type), description, limits."""

    name: str
    default: Any
    description: str
    choices: Sequence[Any] | None = None
    min: float | None = None
    max: float | None = None
    read_only: bool = False
    # Extra check: returns an error text, or None when the value is fine.
    check: Callable[[Any], str | None] | None = field(default=None, compare=False)

    @property
    def kind(self) -> type:
        """The parameter's type: the default's (``list`` for a list or tuple default)."""
        if isinstance(self.default, (list, tuple)):
            return list
        return type(self.default)

    def allowed(self) -> str:
        """The allowed values in words ("one of ...", "in [lo, hi]", or "a <type>")."""
        parts = []
        if self.choices is not None:
            parts.append("one of " + ", ".join(repr(c) for c in self.choices))
        if self.min is not None or self.max is not None:
            lo = "-inf" if self.min is None else f"{self.min:g}"
            hi = "inf" if self.max is None else f"{self.max:g}"
            parts.append(f"in [{lo}, {hi}]")
        return " and ".join(parts) or f"a {self.kind.__name__}"

    def error(self, value: Any) -> str | None:
        """None if `value` is valid, else a message naming this parameter and the allowed values."""
        kind = self.kind
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if kind is list:
            ok = isinstance(value, (list, tuple))
        else:
            ok = isinstance(value, kind) and not (kind is not bool and isinstance(value, bool))
        if not ok:
            return f"parameter '{self.name}' must be a {kind.__name__}, got {value!r}"
        if kind is float and math.isnan(value):
            return f"parameter '{self.name}' is NaN; allowed: {self.allowed()}"
        if self.choices is not None and value not in self.choices:
            return f"parameter '{self.name}' = {value!r} is not allowed; allowed: {self.allowed()}"
        if self.min is not None and value < self.min or self.max is not None and value > self.max:
            return f"parameter '{self.name}' = {value!r} is out of range; allowed: {self.allowed()}"
        if self.check is not None:
            problem = self.check(value)
            if problem:
                return f"parameter '{self.name}' = {value!r}: {problem}"
        return None


class ParamSchema:
    """A node's parameters (unique names): validated ROS-free (check) or declared on a node."""

    def __init__(self, *params: Param):
        names = [p.name for p in params]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate parameter names in schema: {names}")
        self.params = {p.name: p for p in params}

    def check(self, values: dict[str, Any]) -> SimpleNamespace:
        """Validate a full set of values (ROS-free); returns them as attributes."""
        errors = [err for name, p in self.params.items()
                  if (err := p.error(values.get(name, p.default)))]
        if errors:
            raise ParameterError("; ".join(errors))
        return SimpleNamespace(**{n: values.get(n, p.default) for n, p in self.params.items()})

    def declare(self, node) -> SimpleNamespace:
        """Declare every parameter on an rclpy node, validate, and keep later sets validated.

        Raises ParameterError (the node should not start) when a start-up value is invalid.
        """
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
        from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

        for p in self.params.values():
            desc = ParameterDescriptor(description=p.description, read_only=p.read_only)
            extra = []
            if p.choices is not None:
                extra.append("allowed: " + ", ".join(map(str, p.choices)))
            if p.min is not None and p.max is not None and p.kind is float:
                desc.floating_point_range = [FloatingPointRange(from_value=float(p.min), to_value=float(p.max))]
            elif p.min is not None and p.max is not None and p.kind is int:
                desc.integer_range = [IntegerRange(from_value=int(p.min), to_value=int(p.max), step=1)]
            if extra:
                desc.additional_constraints = "; ".join(extra)
            default = list(p.default) if p.kind is list else p.default
            if default == []:
                # rclpy would type an empty list as a byte array and then reject ['/a']: declare
                # it as a string array without a value (read back as [] below)
                from rclpy.parameter import Parameter
                default = Parameter.Type.STRING_ARRAY
            try:
                node.declare_parameter(p.name, default, desc)
            except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
                # rclpy applies the descriptor's range/type at declaration; say it our way
                raise ParameterError(f"parameter '{p.name}' rejected ({exc}); allowed: {p.allowed()}") from None
        from rclpy.exceptions import ParameterUninitializedException

        values = {}
        for n in self.params:
            try:
                values[n] = node.get_parameter(n).value
            except ParameterUninitializedException:
                values[n] = []     # an empty string array left unset
        result = self.check(values)

        def on_set(changes):
            for change in changes:
                p = self.params.get(change.name)
                if p is None:
                    continue
                err = p.error(change.value)
                if err:
                    return SetParametersResult(successful=False, reason=err)
            return SetParametersResult(successful=True)

        node.add_on_set_parameters_callback(on_set)
        return result
