"""
The serial backend's stress study.

100 kills of the board under a streaming rig_node (about a minute).

python bench/serial_stress.py [--cycles N]; see stickslip_ros.tools.serial_stress.
"""

import sys

from stickslip_ros.tools.serial_stress import main

if __name__ == '__main__':
    sys.exit(main())
