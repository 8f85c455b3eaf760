"""
Typed parameter sets: dataclass fields that carry their unit, range and meaning.

The same metadata validates a set in plain Python and becomes the ROS
``ParameterDescriptor`` in the node glue, so a range is written down once.
Nested dataclasses flatten to dotted names (``friction.coulomb``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Iterator

import numpy as np


@dataclass(frozen=True)
class Spec:
    """What a parameter means: unit (SI), description, closed range or choices."""

    unit: str
    doc: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False   # fixed once the node runs (e.g. the backend)

    def describe(self) -> str:
        text = self.doc + (f' [{self.unit}]' if self.unit else '')
        if self.choices:
            text += ', one of ' + ', '.join(self.choices)
        return text

    def check(self, name: str, value: Any) -> None:
        """Raise ValueError naming the parameter if ``value`` breaks this spec."""
        if self.choices is not None:
            if value not in self.choices:
                raise ValueError(f'{name} = {value!r} is not one of: {", ".join(self.choices)}')
            return
        if isinstance(value, str) or (
            isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
        ):
            return
        if type(value) in (float, int):   # most leaves; numpy's reductions cost 10x on these
            finite = math.isfinite(value)
            below = self.lo is not None and value < self.lo
            above = self.hi is not None and value > self.hi
        else:   # an array: one machine per element (a batch of simulated rigs)
            arr = np.asarray(value)
            if arr.dtype == bool:
                return
            finite = bool(np.all(np.isfinite(arr)))
            below = self.lo is not None and bool(np.any(arr < self.lo))
            above = self.hi is not None and bool(np.any(arr > self.hi))
        if not finite:
            raise ValueError(f'{name} = {value} is not a finite number')
        unit = f' {self.unit}' if self.unit else ''
        if below:
            raise ValueError(f'{name} = {value}{unit} is below its minimum {self.lo}{unit}')
        if above:
            raise ValueError(f'{name} = {value}{unit} is above its maximum {self.hi}{unit}')


def param(default: Any, unit: str, doc: str, lo: float | None = None, hi: float | None = None,
          choices: tuple[str, ...] | None = None, read_only: bool = False) -> Any:
    """Return a dataclass field with its :class:`Spec`."""
    return dataclasses.field(
        default=default, metadata={'spec': Spec(unit, doc, lo, hi, choices, read_only)}
    )


def nested(cls: type) -> Any:
    """Return a dataclass field holding a nested parameter group (default-constructed)."""
    return dataclasses.field(default_factory=cls)


def iter_specs(obj: Any, prefix: str = '') -> Iterator[tuple[str, Any, Spec]]:
    """Yield (dotted name, value, spec) for every leaf parameter of a dataclass instance."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        name = prefix + f.name
        if dataclasses.is_dataclass(value):
            yield from iter_specs(value, name + '.')
        elif 'spec' in f.metadata:
            yield name, value, f.metadata['spec']


def check_below(obj: Any, prefix: str, low: str, high: str) -> None:
    """
    Raise ValueError unless parameter ``low`` of ``obj`` is below ``high``.

    For a range such as the travel.
    """
    a, b = getattr(obj, low), getattr(obj, high)
    if a >= b:
        raise ValueError(f'{prefix}{low} ({a}) must be below {prefix}{high} ({b})')


def check(obj: Any, prefix: str = '') -> None:
    """Validate every leaf of ``obj`` against its spec (ValueError with the reason)."""
    for name, value, spec in iter_specs(obj, prefix):
        spec.check(name, value)


def with_changes(obj: Any, changes: dict[str, Any]) -> Any:
    """
    Return a copy of ``obj`` with dotted-name ``changes`` applied; nested groups are rebuilt.

    Unknown names raise KeyError. No validation here: call the result's
    ``validate()`` so that cross-field rules apply to the whole new set.
    """
    groups: dict[str, dict[str, Any]] = {}
    direct: dict[str, Any] = {}
    names = {f.name for f in dataclasses.fields(obj)}
    for key, value in changes.items():
        head, _, rest = key.partition('.')
        if head not in names:
            raise KeyError(key)
        if rest:
            groups.setdefault(head, {})[rest] = value
        else:
            direct[head] = value
    for head, sub in groups.items():
        direct[head] = with_changes(getattr(obj, head), sub)
    return dataclasses.replace(obj, **direct)


class NodeParameters:
    """
    Base of a node's whole parameter set: a sample rate ``rate_hz`` and dotted-name updates.

    Subclasses are frozen dataclasses with a ``rate_hz`` field and a
    ``validate()`` that checks the whole set and returns it.
    """

    @property
    def dt(self) -> float:
        """Sample period in s."""
        return 1.0 / self.rate_hz

    def with_changes(self, changes: dict[str, Any]):
        """Return a validated copy with dotted-name changes; ValueError/KeyError say why."""
        return with_changes(self, changes).validate()
