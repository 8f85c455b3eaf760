"""
How soon a node started beside this package's nodes learns them: they announce every 0.1 s.

Fast DDS, the middleware of a default Jazzy install, announces a participant five times 0.1 s
apart when it starts, then every 3 s. The participants already there hear a newcomer's first
announcements at once, but the newcomer learns each of them only from that one's next periodic
announcement, and no endpoint of theirs before: up to 3 s (1-2.5 s measured here beside a real-time
rig and controller). A controller started beside another would find the actuator free all that
while. With the package's participants announcing every 0.1 s (``fastdds_discovery.xml``) a
newcomer of any kind learns them at once (measured beside the rig and a controller in real time,
every 0.2 s: 0.006-0.09 s in 6 of 6, against 0.006-2.2 s), at ten small datagrams a second per
participant and participant it knows.

The profile is the process's Fast DDS default profile only when the user has not chosen their own
(``FASTRTPS_DEFAULT_PROFILES_FILE``, ``FASTDDS_DEFAULT_PROFILES_FILE``, or a
``DEFAULT_FASTRTPS_PROFILES.xml`` in the working directory) and the middleware is Fast DDS;
everything else about the participant stays Fast DDS's default. The variable is set in the
process's environment, so the processes it starts use it as well.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import MutableMapping

PROFILE = Path(__file__).with_name('fastdds_discovery.xml')
CHOSEN = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
CWD_PROFILE = 'DEFAULT_FASTRTPS_PROFILES.xml'   # Fast DDS loads it from the working directory


def announce_often(environ: MutableMapping[str, str] = os.environ) -> bool:
    """
    Make the package's discovery profile the Fast DDS default, unless another is chosen.

    Call before ``rclpy.init``. Return whether it was set.
    """
    if not environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp').startswith('rmw_fastrtps'):
        return False
    if any(environ.get(v) for v in CHOSEN) or Path(CWD_PROFILE).exists():
        return False
    environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
    return True
