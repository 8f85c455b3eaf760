"""
Two controllers on one rig, 20 trials with random start order and timing (a few minutes).

python bench/ownership_trials.py [--trials N] [--lockstep]
(stickslip_ros.tools.ownership_trials).
"""

import sys

from stickslip_ros.tools.ownership_trials import main

if __name__ == '__main__':
    sys.exit(main())
