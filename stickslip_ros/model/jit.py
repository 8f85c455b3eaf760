"""
Compiled kernels: numba when it is installed, the same Python functions when it is not.

A kernel is written once, on plain floats (``math`` and comparisons), and is
the implementation: :func:`kernel` compiles it with numba (``njit``, cached
on disk so a second start pays no compile time); ``kernel(...).py_func`` is
the same source uncompiled, which also runs on numpy arrays where a kernel
uses only numpy-compatible operations (the friction curves, vectorised over
samples). Without numba the kernels run uncompiled (slowly) and
:data:`STATUS` says so; ``NUMBA_DISABLE_JIT=1`` does the same on purpose.
"""

from __future__ import annotations

import logging
import os

try:
    import numba
except ImportError:   # the package still runs, uncompiled
    numba = None

COMPILED = numba is not None and os.environ.get('NUMBA_DISABLE_JIT', '0') in ('', '0')
STATUS = (
    f'kernels compiled with numba {numba.__version__}'
    if COMPILED
    else (
        'numba disabled (NUMBA_DISABLE_JIT)'
        if numba is not None
        else 'numba not installed: the plant runs uncompiled, about 50x slower (pip install numba)'
    )
)
if numba is None:
    logging.getLogger('stickslip_ros').warning(STATUS)


def kernel(fn):
    """``fn`` compiled for the CPU (numba njit, disk cache); ``.py_func`` is ``fn`` itself."""
    if not COMPILED:   # numba's njit under NUMBA_DISABLE_JIT returns fn without a py_func
        fn.py_func = fn
        return fn
    return numba.njit(cache=True)(fn)


def parallel_kernel(fn):
    """As :func:`kernel`, with ``prange`` loops run across the cores."""
    if not COMPILED:
        fn.py_func = fn
        return fn
    return numba.njit(cache=True, parallel=True)(fn)


def direct(fn, *args):
    """
    Return the compiled ``fn`` for the types of ``args``, called without numba's dispatch.

    It skips the type check of every argument at every call: 0.7 of 1.4 us per call of the
    plant's nine-argument kernel. Call it only with arguments of those types. Under
    ``NUMBA_DISABLE_JIT`` or without numba it is ``fn``.
    """
    if not COMPILED:
        return fn
    fn(*args)   # compiled (or loaded from the disk cache) for these types now
    return fn.get_overload(tuple(numba.typeof(a) for a in args))


prange = numba.prange if numba is not None else range
