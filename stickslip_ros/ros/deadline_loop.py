"""
A sampling thread on absolute deadlines ``t_k = t_0 + k T`` of the monotonic clock.

This is ros2_control's loop.

The thread sleeps until :data:`SPIN` before each deadline, spins to it, and
calls ``work(missed)``. A tick that starts a whole period or more after its
deadline skips the deadlines it has passed (``missed`` of them, handed to
``work``) and keeps to the grid: the schedule does not drift after a stall and
no burst of catch-up ticks follows it. The thread asks for SCHED_FIFO where
the OS allows it and keeps normal priority where it does not;
:attr:`DeadlineLoop.scheduling` says which it got. Python threads share one
interpreter lock: a thread that wakes waits for it up to the switch interval
(5 ms by default), so starting a loop lowers the process's interval to
:data:`SWITCH_INTERVAL` (measured here: a busy main thread let 853 of 5000
deadlines through at 5 ms, 4982 at 0.1 ms).
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
from typing import Callable

# s before a deadline the thread stops sleeping and spins (a sleep wakes 50-100 us late)
SPIN = 1e-4
# s, the longest the loop waits for the interpreter lock held by another thread
SWITCH_INTERVAL = 1e-4


def raise_priority(priority: int) -> str:
    """
    Ask for SCHED_FIFO ``priority`` (1-99) for the calling thread; 0: normal priority.

    Normal even where the thread that made it had a real-time priority. What it got, in words.
    """
    if priority <= 0:
        with contextlib.suppress(AttributeError, OSError):
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        return 'normal (loop_priority 0)'
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))   # pid 0: this thread
    except (AttributeError, OSError):   # not Linux, or no CAP_SYS_NICE / rtprio limit
        return f'normal (SCHED_FIFO {priority} not permitted)'
    return f'SCHED_FIFO {priority}'


def raise_process_priority(priority: int) -> str:
    """
    Ask for SCHED_FIFO ``priority`` (1-99; 0: do not ask) for every thread of this process.

    The threads at normal priority only: the executor's and the middleware's (the DDS threads that
    receive each sample; the executor's thread alone at SCHED_FIFO still lost 15 % of the samples
    with one core busy, every thread none). A thread that already has a real-time priority (a
    rig's sampling thread in the same process) keeps it; threads made later inherit their
    maker's. What it got, in words.
    """
    if priority <= 0:
        return 'normal (loop_priority 0)'
    try:
        tasks = [int(t) for t in os.listdir('/proc/self/task')]
        raised = 0
        for tid in tasks:
            try:
                if os.sched_getscheduler(tid) == os.SCHED_OTHER:
                    os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
                    raised += 1
            except ProcessLookupError:   # a thread that has ended since the listing
                pass
    except (AttributeError, OSError):   # not Linux, or no CAP_SYS_NICE / rtprio limit
        return f'normal (SCHED_FIFO {priority} not permitted)'
    if not raised:
        return 'unchanged (every thread has a real-time priority already)'
    return f'SCHED_FIFO {priority} ({raised} threads)'


def lower_process_priority() -> str:
    """
    Put every SCHED_FIFO thread of this process back to normal priority; what it did, in words.

    For a process that turns out to run in lockstep sim time (:func:`raise_process_priority`
    says why it should not keep a real-time priority there).
    """
    try:
        lowered = 0
        for tid in (int(t) for t in os.listdir('/proc/self/task')):
            try:
                if os.sched_getscheduler(tid) == os.SCHED_FIFO:
                    os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
                    lowered += 1
            except ProcessLookupError:
                pass
    except (AttributeError, OSError):
        return 'normal'
    return f'normal ({lowered} threads back from SCHED_FIFO)' if lowered else 'normal'


class DeadlineLoop:
    """
    Calls ``work(missed)`` once per period ``T`` (s) on its own thread, at absolute deadlines.

    ``missed`` is the number of deadlines skipped just before this one (0
    when on time). ``clock`` (s) and ``sleep`` are injectable so that
    :meth:`run` can be driven without real time. An exception from ``work``
    ends the loop and is kept in :attr:`failure`.
    """

    def __init__(
        self,
        period: float,
        work: Callable[[int], None],
        priority: int = 0,
        name: str = 'sampling',
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ):
        self.period, self.work, self.priority, self.name = period, work, priority, name
        self.clock, self.sleep = clock, sleep
        self.scheduling = 'not started'
        self.ticks = 0          # calls of work
        self.missed = 0         # deadlines skipped
        self.failure = ''       # why the loop ended early, if it did
        self._stop = threading.Event()
        self.thread: threading.Thread | None = None

    def start(self) -> None:
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL))
        self.thread = threading.Thread(target=self._main, name=self.name, daemon=True)
        self.thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """End the loop after the tick that runs; wait for the thread."""
        self._stop.set()
        if self.thread is not None and self.thread is not threading.current_thread():
            self.thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self.thread is not None and self.thread.is_alive()

    def _main(self) -> None:
        self.scheduling = raise_priority(self.priority)
        try:
            self.run(self._stop.is_set)
        except (
            Exception
        ) as e:  # reported by the owner (diagnostics), not a dead thread's traceback
            self.failure = f'{type(e).__name__}: {e}'

    def run(self, stopped: Callable[[], bool]) -> None:
        """Tick until ``stopped()`` is true (the thread's body)."""
        t0, k = self.clock(), 0
        while not stopped():
            k += 1
            deadline = t0 + k * self.period
            rest = deadline - self.clock()
            if rest > SPIN:
                self.sleep(rest - SPIN)
            while self.clock() < deadline:
                pass
            behind = int((self.clock() - deadline) / self.period)   # whole periods already gone
            k += behind
            self.missed += behind
            self.ticks += 1
            self.work(behind)
