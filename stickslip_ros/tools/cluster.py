"""
Independent study jobs on a Dask cluster, or one after another without Dask.

The studies (``control_study``, ``identification_study``) hand their independent jobs (a
population of machines under one controller, one seeded identification run) to :func:`run_jobs`.
With ``dask.distributed`` installed (``pip install .[cluster]``) they run on a local cluster of
one single-threaded worker process per core, or on the cluster whose scheduler ``--scheduler``
names, with a progress line on stderr. Without it they run serially, and say so once. A job is
a pure function of its arguments (the seeds are in them), so the results are the same either
way, in the order of the jobs.
"""

from __future__ import annotations

import os
import sys
from typing import Any, Callable, Sequence

_SAID = False
CONNECT_TIMEOUT = 10.0   # s to reach a scheduler named by address


class ClusterError(RuntimeError):
    """No Dask scheduler at the address given; the message says which and why."""


def available() -> bool:
    """Whether dask.distributed can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def run_jobs(fn: Callable[..., Any], jobs: Sequence, scheduler: str | None = None,
             workers: int | None = None, label: str = 'jobs', serial: bool = False) -> list:
    """
    Return ``[fn(*job) for job in jobs]``, the jobs (argument tuples) spread over a Dask cluster.

    ``scheduler``: the address of a running scheduler (``tcp://host:8786``); None starts a
    local cluster of ``workers`` processes (default: the machine's cores) for the call.
    ``serial`` or no Dask: one job after another in this process. ``fn`` must be importable by
    the workers (a module-level function). :class:`ClusterError` when ``scheduler`` cannot be
    reached within ``CONNECT_TIMEOUT``.
    """
    global _SAID
    jobs = list(jobs)
    if serial or not jobs:
        return [fn(*j) for j in jobs]
    if not available():
        if not _SAID:
            print('stickslip_ros: dask.distributed is not installed (pip install .[cluster]): '
                  'the study runs serially', file=sys.stderr)
            _SAID = True
        return [fn(*j) for j in jobs]
    from distributed import Client, LocalCluster, as_completed

    if scheduler:
        try:
            client, cluster = Client(scheduler, timeout=f'{CONNECT_TIMEOUT}s'), None
        except (OSError, TimeoutError, ValueError) as e:
            raise ClusterError(f'no Dask scheduler at {scheduler!r}: {e}') from None
    else:
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        futures = [client.submit(fn, *j, pure=False) for j in jobs]
        index = {f.key: i for i, f in enumerate(futures)}
        out: list = [None] * len(jobs)
        for done, future in enumerate(as_completed(futures), 1):
            out[index[future.key]] = future.result()
            print(f'\r  {label}: {done}/{len(jobs)}', end='', file=sys.stderr, flush=True)
        print(file=sys.stderr)
        return out
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
