"""
The interface of a hardware backend: a device that samples on its own clock.

``rig_node`` hands the backend a callback with :meth:`HardwareBackend.start`;
the backend calls it from its own thread with each new
:class:`~stickslip_ros.core.rig.Sample` (SI units, speeds estimated from the
transducer and the accelerometer), and the node answers with :meth:`write`
(force N, drive speed m/s), which the device applies at its next sample. The
node's :class:`~stickslip_ros.model.safety.ActuatorGuard` limits every command
before it is written; :meth:`faults` reports the link's own conditions.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Callable

from ..rig.config import RigConfig
from ..rig.sample import Sample


class BackendError(RuntimeError):
    """
    A backend that cannot start (library, device or port missing).

    The message says what to do.
    """


class HardwareBackend(ABC):
    """
    A real rig: opened once, started with a sample callback, written to, closed.

    ``PREFIX`` and ``PARAMS`` name the backend's own parameter group (a
    dataclass of :func:`~stickslip_ros.params.param` fields), declared by
    ``rig_node`` under ``PREFIX.``; its values arrive as ``params``.
    """

    simulated = False
    PREFIX: str | None = None
    PARAMS: type | None = None

    def __init__(self, cfg: RigConfig, params=None):
        self.cfg = cfg
        self.params = params

    @abstractmethod
    def open(self) -> None:
        """Acquire the device; BackendError with the reason when it is not there."""

    @abstractmethod
    def start(self, on_sample: Callable[[Sample], None]) -> None:
        """Begin sampling at ``cfg.rate_hz``; ``on_sample`` runs in the backend's thread."""

    @abstractmethod
    def write(self, effort: float, drive_velocity: float, enable: bool = True) -> None:
        """
        Write the force (N) and drive speed (m/s) for the device's next sample.

        ``enable`` False is zero force.
        """

    @abstractmethod
    def faults(self) -> dict[str, tuple[int, str]]:
        """Conditions of the link or device: key -> (level, message); empty when healthy."""

    @abstractmethod
    def close(self) -> None:
        """Zero force, stop sampling, release the device."""

    def configure(self, cfg: RigConfig, params=None) -> None:
        """Take new runtime parameters (the read-only ones stay)."""
        self.cfg = cfg
        if params is not None:
            self.params = params
