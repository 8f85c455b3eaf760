"""
Parameters of the ``serial`` backend.

``rig_node`` declares them under ``serial.`` when the backend is selected.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...params import param


@dataclass(frozen=True)
class SerialParams:
    """
    The ``serial`` backend's parameters (``serial.*``).

    The port, and what counts as a faulty link.
    """

    port: str = param('/dev/ttyACM0', '', 'serial device of the board', read_only=True)
    baud: int = param(
        921600, 'bit/s', 'baud rate (ignored by USB CDC boards)', 1200, 12000000, read_only=True
    )
    timeout: float = param(
        0.05, 's', 'no valid sample for this long is a stalled link: zero force, ERROR', 1e-3, 10.0
    )
    reconnect_period: float = param(0.5, 's', 'how often a lost port is reopened', 0.01, 60.0)
    max_bad_frames: int = param(
        10,
        '',
        'corrupt frames per second above which the link is faulty: zero force, ' 'ERROR',
        0,
        100000,
    )
