"""Rig backends: what ``rig_node`` drives, selected by its ``backend`` parameter.

- ``sim``: the simulated plant (:class:`stickslip_ros.core.rig.SimRig`), stepped by the node;
- ``serial``: an I/O board over a serial port (:mod:`.serial_link`, protocol in :mod:`.protocol`,
  an emulator of the board in :mod:`.emulator`);
- ``nidaqmx``: a National Instruments DAQ device, as on the paper's rig (:mod:`.nidaqmx_backend`);
- third-party backends: a class registered under the entry-point group ``stickslip_ros.backends``
  with the interface of :class:`.base.HardwareBackend`.
"""
from __future__ import annotations

from ..core.rig import ENTRY_POINTS, RigConfig, SimRig
from .base import BackendError, HardwareBackend


def open_backend(cfg: RigConfig):
    """The backend ``cfg.backend`` names, opened; BackendError says why it cannot be."""
    name = cfg.backend
    if name == 'sim':
        return SimRig(cfg)
    if name == 'serial':
        from .serial_link import SerialBackend
        cls = SerialBackend
    elif name == 'nidaqmx':
        from .nidaqmx_backend import NidaqmxBackend
        cls = NidaqmxBackend
    else:
        from importlib.metadata import entry_points
        found = [ep for ep in entry_points(group=ENTRY_POINTS) if ep.name == name]
        if not found:
            raise BackendError(f'no backend {name!r} (built in: sim, serial, nidaqmx; none installed under '
                               f'the entry-point group {ENTRY_POINTS} by that name)')
        cls = found[0].load()
    backend = cls(cfg)
    backend.open()
    return backend


__all__ = ['BackendError', 'HardwareBackend', 'open_backend']
