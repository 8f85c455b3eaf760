"""
The ``serial`` backend: an I/O board over a serial port.

:mod:`.protocol` the framed binary protocol, :mod:`.link` the host side,
:mod:`.emulator` the board played by the simulated rig on a pty,
:mod:`.params` the ``serial.*`` parameters.
"""
