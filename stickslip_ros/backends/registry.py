"""
Which backend a name selects: the built-in ones and those installed under an entry-point group.

The entry points are read only when a backend other than the built-in ones
is asked for, not at import.
"""

from __future__ import annotations

from .base import BackendError

ENTRY_POINTS = 'stickslip_ros.backends'   # group where third-party backends register a class
BUILTIN = ('sim', 'serial', 'nidaqmx')


def backend_class(name: str) -> type | None:
    """
    Return the class of hardware backend ``name``.

    None for ``sim``. BackendError when there is none.
    """
    if name == 'sim':
        return None
    if name == 'serial':
        from .serial.link import SerialBackend
        return SerialBackend
    if name == 'nidaqmx':
        from .daq.backend import NidaqmxBackend
        return NidaqmxBackend
    from importlib.metadata import entry_points
    found = [ep for ep in entry_points(group=ENTRY_POINTS) if ep.name == name]
    if not found:
        raise BackendError(
            f'no backend {name!r} (built in: {", ".join(BUILTIN)}; none installed under '
            f'the entry-point group {ENTRY_POINTS} by that name)'
        )
    return found[0].load()


def builtin_prefixes() -> set[str]:
    """Return the parameter groups (``serial``, ``daq``) of the built-in hardware backends."""
    return {backend_class(name).PREFIX for name in BUILTIN if name != 'sim'}
