"""
The same lockstep identification 20 times, half of them with both cores busy (about 25 minutes).

python bench/lockstep_repeat.py [--runs N] (stickslip_ros.tools.lockstep_repeat).
"""

import sys

from stickslip_ros.tools.lockstep_repeat import main

if __name__ == '__main__':
    sys.exit(main())
