"""
The ``nidaqmx`` backend: a National Instruments DAQ device, as on the paper's rig.

:mod:`.backend` the device I/O, :mod:`.params` the ``daq.*`` parameters.
"""
