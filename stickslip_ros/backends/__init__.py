"""
Rig backends: what ``rig_node`` drives, selected by its ``backend`` parameter.

- ``sim``: the simulated plant (:class:`stickslip_ros.rig.sim.SimRig`), stepped by the node;
- ``serial``: an I/O board over a serial port (:mod:`.serial`: protocol, host link, board
  emulator);
- ``nidaqmx``: a National Instruments DAQ device, as on the paper's rig (:mod:`.daq`);
- third-party backends: a class registered under the entry-point group ``stickslip_ros.backends``
  with the interface of :class:`.base.HardwareBackend`.

A hardware backend declares its own parameter group (``PREFIX`` and the
dataclass ``PARAMS``), which ``rig_node`` declares as ROS parameters beside
its own when that backend is selected (``serial.*``, ``daq.*``).
"""

from __future__ import annotations

from .base import BackendError, HardwareBackend
from .registry import ENTRY_POINTS, backend_class, builtin_prefixes

__all__ = ['BackendError', 'ENTRY_POINTS', 'HardwareBackend', 'backend_class', 'builtin_prefixes']
