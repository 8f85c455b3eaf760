"""
The closed-loop studies of the controllers (the README's closed-loop tables).

See stickslip_ros.tools.control_study.

Run: python bench/control_study.py [--quick] [--only p2p machines damping tracking]
About 6 minutes on 2 cores (the population parts on a local Dask cluster).
"""

import sys

from stickslip_ros.tools.control_study import main

if __name__ == '__main__':   # a Dask worker starts by loading this file again
    sys.exit(main())
