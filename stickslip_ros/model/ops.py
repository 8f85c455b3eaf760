"""
Two array backends with one vocabulary: numpy for batches, ``math`` for one machine.

The actuator guard decides every sample's force, for one machine in a node
or for a batch in a study. For a single machine numpy's per-call overhead
(about 1 us) would dominate, so the same code runs on plain floats through
:data:`SCALAR`, and on arrays (one element per machine) through :data:`ARRAY`.
(The plant's integrator is a compiled kernel instead, :mod:`.jit`.)
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np


def _sign(v: float) -> float:
    return float((v > 0) - (v < 0))


def _where(cond, a, b):
    return a if cond else b


def _clip(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)   # NaN and -0.0 pass, as through np.clip


SCALAR = SimpleNamespace(
    exp=math.exp,
    sin=math.sin,
    cos=math.cos,
    sqrt=math.sqrt,
    tanh=math.tanh,
    abs=abs,
    clip=_clip,
    sign=_sign,
    where=_where,
    minimum=min,
    maximum=max,
    asarray=float,
    isfinite=math.isfinite,
    any=bool,
    all=bool,
)
ARRAY = SimpleNamespace(
    exp=np.exp,
    sin=np.sin,
    cos=np.cos,
    sqrt=np.sqrt,
    tanh=np.tanh,
    abs=np.abs,
    clip=np.clip,
    sign=np.sign,
    where=np.where,
    minimum=np.minimum,
    maximum=np.maximum,
    asarray=lambda v: np.asarray(v, dtype=float),
    isfinite=np.isfinite,
    any=np.any,
    all=np.all,
)


def backend_for(*values) -> SimpleNamespace:
    """ARRAY if any value is a numpy array (a batch of machines or samples), else SCALAR."""
    for v in values:   # a loop, not any(): this runs several times a sample
        if isinstance(v, (np.ndarray, list, tuple)):
            return ARRAY
    return SCALAR
