"""
Declare a core parameter dataclass as ROS parameters and keep it in sync.

Each leaf field becomes a parameter with a ``ParameterDescriptor`` built from
its :class:`~stickslip_ros.params.Spec` (unit, range, choices, read-only).
Runtime changes are validated on the whole new set and applied atomically
through ``apply``, or refused with the validation's reason.
"""

from __future__ import annotations

from typing import Any, Callable

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node

from ..params import Spec, check, iter_specs, with_changes


class ConfigError(ValueError):
    """A parameter set given at start-up that cannot run; the message says why."""


def descriptor(name: str, value: Any, spec: Spec) -> ParameterDescriptor:
    d = ParameterDescriptor(name=name, description=spec.describe(), read_only=spec.read_only)
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    elif isinstance(value, bool):
        pass
    elif isinstance(value, int) and spec.lo is not None and spec.hi is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    elif isinstance(value, float) and spec.lo is not None and spec.hi is not None:
        d.floating_point_range = [
            FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)
        ]
    return d


class ParameterBinding:
    """
    Owns one parameter group of a node.

    Declares it, validates changes, hands new sets to ``apply``.

    ``prefix`` puts the group's names under ``prefix.`` (a backend's own
    parameters); a node may hold several bindings, each answering for its
    own names only.
    """

    def __init__(self, node: Node, defaults: Any, apply: Callable[[Any], None], prefix: str = '',
                 refuse: Callable[[Any, Any], str] | None = None):
        """``refuse(old, new)``: why a valid new set cannot run now ('' when it can)."""
        self.node = node
        self.apply = apply
        self.refuse = refuse
        self.prefix = prefix + '.' if prefix else ''
        leaves = list(iter_specs(defaults, self.prefix))
        self.names = {name for name, _, _ in leaves}
        try:
            for name, value, spec in leaves:
                node.declare_parameter(name, value, descriptor(name, value, spec))
        except Exception as e:   # wrong type or out of range in an override file
            raise ConfigError(str(e)) from None
        given = {name: node.get_parameter(name).value for name, _, _ in leaves}
        try:
            self.config = self._changed(defaults, given)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        node.add_on_set_parameters_callback(self._on_set)

    def _changed(self, base: Any, changes: dict[str, Any]) -> Any:
        """Return a validated copy of ``base`` with the (full-named) ``changes``."""
        new = with_changes(
            base, {name[len(self.prefix):]: value for name, value in changes.items()}
        )
        if hasattr(new, 'validate'):
            return new.validate()
        check(new, self.prefix)
        return new

    def _on_set(self, params) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in self.names}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            new = self._changed(self.config, changes)
        except ValueError as e:
            return SetParametersResult(successful=False, reason=str(e))
        why = self.refuse(self.config, new) if self.refuse is not None else ''
        if why:
            return SetParametersResult(successful=False, reason=why)
        self.config = new
        self.apply(new)
        return SetParametersResult(successful=True)
