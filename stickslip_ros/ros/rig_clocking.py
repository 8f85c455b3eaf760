"""
How ``rig_node`` is clocked.

Lockstep with the simulated rig, real time with it, or by a hardware backend.

Each class owns what its way of sampling needs (timers, the backend, the loop
timing) and gives the node the same few things: the rig time ``now()``, the
guard that limits every command, the force applied, a hook per input, and
``lock``: the node's callbacks (commands, parameters, services, diagnostics)
hold it while they touch the rig, and a sampling thread holds it for a whole
sample, so a change lands between two samples, never inside one.

- :class:`Lockstep` (sim): publishes ``/clock`` and the sample, waits for the
  ``effort_command`` that answers it, then advances one period. It never runs
  on past a commander that is there (its publisher matched), however long it
  takes: only one that has gone lets the rig run free (in bursts of
  ``FREE_RUN_BURST`` with a rest between, so that discovery keeps up). With
  ``lockstep_start: commander`` it holds at t = 0 until its first commander is
  there and hears the samples, so that a run is the same every time; with
  ``free`` it runs free until then.
- :class:`RealTime` (sim): samples at ``rate_hz`` on the wall clock and
  applies the latest command at the next sample: on a thread of its own at
  absolute deadlines (``loop: thread``, :mod:`.deadline_loop`) or on an
  executor timer (``loop: timer``, the baseline); a late tick catches up
  the periods it missed, so the plant keeps to the wall clock.
- :class:`Hardware`: the device samples on its own clock and the backend's
  thread hands each sample over; every sample and every command is answered
  with the guarded force, and zero force while the backend reports an ERROR.
"""

from __future__ import annotations

import threading
import time

from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg

from ..model.safety import ERROR, WARN, ActuatorGuard
from ..rig.config import RigConfig
from ..rig.sample import Sample
from ..rig.sim import SimRig
from .common import RELIABLE, SAMPLES, publishers_of, ros_time, stamp, stamp_ns
from .deadline_loop import DeadlineLoop, raise_priority
from .loop_timing import LoopTiming

LOCKSTEP_WAIT = 0.5   # s of wall time a lockstep sample waits before the rig looks why
LOCKSTEP_AUTOSTART = 1.0   # s of wall time for discovery before the first lockstep sample
FREE_RUN_BURST = 0.01      # s of wall time the rig free-runs between two rests
FREE_RUN_REST = 1e-3       # s of wall time the executor idles after each burst
SETTLE_QUIET = 5e-3  # s of wall time without a command before the rig waits on a new commander
SETTLE_MAX = 0.1           # s of wall time the rig waits at most for that quiet
LISTEN_MAX = 1.0   # s of wall time the rig waits at most for a new commander to hear its samples
RESEND = 0.5   # s of wall time before a sample a new commander has not answered is sent again
HEALTH_PERIOD = 0.01       # s between checks of a hardware backend's faults


class RosTime:
    """Rig time is the node's ROS time (real time, hardware)."""

    node: object

    def now(self) -> float:
        """Rig time in s."""
        return ros_time(self.node)

    def header(self):
        """Return the stamp of a sample taken now."""
        return self.node.get_clock().now().to_msg()


class Simulated:
    """The common part of the two ways of stepping the simulated rig."""

    timing: LoopTiming | None = None

    def __init__(self, node, cfg: RigConfig):
        self.node = node
        self.sim = SimRig(cfg)
        self.guard = self.sim.guard
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.lock = threading.RLock()

    @property
    def applied(self) -> float:
        """Return the force (N) acting over the current period."""
        return self.sim.applied

    @property
    def position(self) -> float:
        """Carriage position for diagnostics, m (the simulated truth)."""
        return self.sim.position

    def configure(self, cfg: RigConfig, params=None) -> None:
        self.sim.configure(cfg)

    def faults(self) -> dict:
        return self.sim.faults()

    def begin(self) -> None:
        """
        Start once the node is complete.

        Nothing to start, the node's timers step the simulated rig.
        """

    def sample(self) -> Sample:
        """One sample period of the simulated rig with the latest command and drive speed."""
        self.node.samples += 1
        return self.sim.step(self.node.drive_speed, self.now())

    def command(self) -> None:
        """Take note that a new effort_command is in the guard."""

    def commanders_changed(self) -> None:
        """Take note that an effort_command publisher came or went."""

    def drive_changed(self) -> None:
        """Take note of a new drive speed; the next sample takes it."""

    def estop(self) -> None:
        """Take note that the guard latched: the next sample applies zero force."""

    def reset(self) -> str:
        self.sim.reset()
        return 'latch cleared, simulated rig reset to rest'

    def close(self) -> None:
        self.sim.close()


class RealTime(Simulated):
    """
    The simulated rig sampled at ``rate_hz`` on the wall clock.

    Every stamp is the sample's plant time.

    The plant does not wait for the computer. With ``loop: thread`` a
    :class:`~.deadline_loop.DeadlineLoop` samples at absolute deadlines of its
    own thread; with ``loop: timer`` (the baseline) an executor timer does.
    A tick that comes late first simulates and publishes the periods it
    missed, with the force held, then the one due; of a stall longer than
    ``MAX_CATCH_UP`` the rest is skipped (the plant pauses, the stamps jump).
    The stamps are the plant's clock anchored to ROS time at the first tick;
    the loop timing counts the late and missed cycles.
    """

    # s of periods a late tick simulates at most (and no more than SAMPLES.depth periods)
    MAX_CATCH_UP = 1.0

    def __init__(self, node, cfg: RigConfig):
        super().__init__(node, cfg)
        self.timing = LoopTiming(cfg.dt)
        self.dt = cfg.dt
        self._anchor()
        # at most what the sample publishers' history holds, so that a lagging reliable reader
        # loses none
        self.max_due = max(1, min(int(round(self.MAX_CATCH_UP / cfg.dt)), SAMPLES.depth))
        self.loop: DeadlineLoop | None = None
        if cfg.loop == 'thread':
            self.loop = DeadlineLoop(
                cfg.dt, self._on_deadline, cfg.loop_priority, name='rig-sampling'
            )
        else:
            node.create_timer(cfg.dt, self._tick, clock=self.steady)

    def _anchor(self) -> None:
        """
        Make the next tick the plant's present.

        Its period count and ROS time start there.
        """
        self._set_origin()
        self.started: float | None = None                   # monotonic time of that tick, s
        self.taken = 0                                       # periods simulated since then

    def _set_origin(self) -> None:
        """
        Put plant time 0 on the ROS time line at now minus the plant's time, in ns.

        A float of ROS time in s resolves only 0.24 us.
        """
        self.origin_ns = self.node.get_clock().now().nanoseconds - int(round(self.sim.time * 1e9))

    def begin(self) -> None:
        """
        Start the sampling thread once the executor spins.

        While the rest of the process is built, the thread would wait for the interpreter lock
        (tens of ms, missed cycles before the first sample).
        """
        if self.loop is not None:
            self.start_timer = self.node.create_timer(1e-3, self._start_loop, clock=self.steady)

    def _start_loop(self) -> None:
        self.start_timer.cancel()
        self.node.destroy_timer(self.start_timer)
        self.loop.start()

    def close(self) -> None:
        if self.loop is not None:
            self.loop.stop()
        super().close()

    def _now_ns(self) -> int:
        """Rig time in ns: the plant's clock on the ROS time line."""
        return self.origin_ns + int(round(self.sim.time * 1e9))

    def now(self) -> float:
        """Rig time in s."""
        return self._now_ns() * 1e-9

    def header(self):
        return stamp_ns(self._now_ns())

    def command(self) -> None:
        self.timing.command()

    def faults(self) -> dict:
        """
        Return the loop's health, and a sampling thread that stopped.

        The rig owns the loop here: a hardware backend's device keeps its own clock and reports its
        own conditions.
        """
        health = self.timing.health()
        out = {**super().faults(), **({'loop': health} if health else {})}
        if self.loop is not None and self.loop.failure:
            out['sampling'] = (ERROR, f'the sampling thread stopped: {self.loop.failure}')
        return out

    def scheduling(self) -> str:
        """How the samples are taken, for diagnostics."""
        return f'thread, {self.loop.scheduling}' if self.loop is not None else 'executor timer'

    def reset(self) -> str:
        message = super().reset()
        self._anchor()
        return message

    def _on_deadline(self, missed: int) -> None:
        """
        Handle a deadline of the sampling thread.

        The sample due now, after the ``missed`` ones before it.
        """
        with self.lock:
            if self.started is None:
                self.node.get_logger().info(f'sampling: {self.scheduling()}')
            self._take(missed + 1)

    def _tick(self) -> None:
        """
        Handle a tick of the executor timer.

        The periods the wall clock says are due since the first tick.
        """
        with self.lock:
            due = 1 if self.started is None else (
                int(round((time.monotonic() - self.started) / self.dt)) + 1 - self.taken)
            self._take(due)

    def _take(self, due: int) -> None:
        """
        Simulate and publish ``due`` periods with the latest command.

        Each is stamped with its plant time.

        The samples of a stall come together, as a buffered DAQ delivers them:
        the controllers are discrete-time laws that need every sample (with
        the missed ones left out, the belt drive's real-time move failed in 8
        of 8 runs, and passed in 8 of 8 with them). Beyond ``max_due`` the
        plant pauses for the rest of the stall (its stamps jump).
        """
        self.timing.tick()
        if self.started is None:
            self.started = time.monotonic()
            self._set_origin()
        if due > self.max_due:
            skipped = (due - self.max_due) * self.dt
            self.started += skipped
            self.origin_ns += int(round(skipped * 1e9))
            due = self.max_due
        for _ in range(due):
            self.node.publish_sample(self.sample(), self.header())
        self.taken += due
        if due > 0:
            self.timing.published()
            self.node.feed()


class Lockstep(Simulated):
    """
    The simulated rig as the clock.

    One period per answered sample, ``/clock`` published with each.
    """

    # s before the first sample; None: start() does it
    AUTOSTART: float | None = LOCKSTEP_AUTOSTART
    REST: float | None = FREE_RUN_REST   # s of rest between free-running bursts; None: no rests

    def __init__(self, node, cfg: RigConfig):
        super().__init__(node, cfg)
        self.clock_pub = node.create_publisher(ClockMsg, '/clock', RELIABLE)
        self.clock_msg = ClockMsg()   # filled again at each step
        self.awaiting = False
        self.waited_since = 0.0
        self.clock_fault: dict = {}
        self.burst_end = 0.0   # monotonic s at which the current free-running burst ends
        self.last_command = -float('inf')   # monotonic s of the newest effort_command
        # the commander the rig waits on sample by sample (set once it hears the samples); and
        # whether one ever was, since lockstep_start 'commander' holds at t = 0 until then
        self.in_loop = False
        self.answers = 0   # answers of the commander in the loop since it came in
        self.resent = 0.0  # monotonic s of the last resend of the sample waited on
        self.commanded = cfg.lockstep_start == 'free'
        self.waiting_told = False   # the current long wait on a commander has been said
        self.settling_since: float | None = None
        # free-running steps come from a periodic steady timer (EventsExecutor has no guard
        # conditions), cancelled while the rig waits or rests, and in bursts with a rest between:
        # while its EventsExecutor was never idle, a controller that joined was not matched for
        # 10 s and more (5 of 6 runs). It is reset only when the rig starts to step, never per
        # step: rclpy 7.1's EventsExecutor, with a 10 us timer reset at every call, called the
        # other timers' callbacks spuriously (8,194 calls of a 0.1 s timer in 2 s), each pushing
        # its next call on by a period, so the 0.1 s watchdog then slept for 800 s and a rig
        # waiting on a silent commander waited for ever
        self.kick = node.create_timer(1e-5, self._free_step, clock=self.steady, autostart=False)
        self.rest = node.create_timer(
            self.REST or FREE_RUN_REST, self._rested, clock=self.steady, autostart=False
        )
        self.settle = node.create_timer(
            SETTLE_QUIET, self._settled, clock=self.steady, autostart=False
        )
        node.create_timer(0.1, self._watchdog, clock=self.steady)
        if self.AUTOSTART is not None:   # give discovery a moment before the first sample
            self.start_timer = node.create_timer(
                self.AUTOSTART, self._autostart, clock=self.steady
            )

    def now(self) -> float:
        return self.sim.time

    def header(self):
        return stamp(self.sim.time)

    def faults(self) -> dict:
        return {**super().faults(), **self.clock_fault}

    def start(self) -> None:
        """Begin or resume stepping."""
        self._run()

    def may_step(self) -> bool:
        """Whether the next period may be simulated (always, here)."""
        return True

    def command(self) -> None:
        self.last_command = time.monotonic()
        if self.awaiting:
            self.awaiting = self.waiting_told = False
            self.answers += 1
            self.step()

    def commanders_changed(self) -> None:
        """
        Count the sample waited on as unanswered by the commanders there now.

        One that took the actuator from one that went had that sample while it was silent, and
        answers only a new one: the resend after ``RESEND`` gives it one.
        """
        self.answers = 0

    def _autostart(self) -> None:
        self.start_timer.cancel()
        self.start()

    def _run(self) -> None:
        """Step freely from the next kick on."""
        if self.kick.is_canceled():
            self.kick.reset()

    def _pause(self, timer) -> None:
        """Stop stepping freely until the one-shot ``timer`` fires."""
        self.kick.cancel()
        timer.reset()

    def _rested(self) -> None:
        """End a rest: the next burst of free-running steps begins."""
        self.rest.cancel()
        self.burst_end = time.monotonic() + FREE_RUN_BURST
        self._free_step()

    def _settled(self) -> None:
        """Look again whether the rig may step (a wait of ``SETTLE_QUIET`` is over)."""
        self.settle.cancel()
        self._free_step()

    def _free_step(self) -> None:
        """
        Take a step of a rig that waits on nobody, or take a commander into the loop first.

        A commander that heard free-running samples still has some of them
        queued; if each of its answers stepped the rig, it would answer
        samples that old for ever after (measured: the belt drive oscillated
        +-11 counts with the controller a few samples behind). So the rig
        waits until the commands have been quiet ``SETTLE_QUIET`` (at most
        ``SETTLE_MAX``), and until the commander hears the samples (its node
        subscribes ``joint_states`` and the rig's publisher has matched every
        subscriber: a sample it never got would be waited on for ever), then
        publishes the sample it waits on. With ``lockstep_start: commander``
        the rig holds at t = 0 until its first commander is in the loop.
        """
        now = time.monotonic()
        if self.node.commanders() > 0:
            self.settling_since = self.settling_since or now
            settling = now - self.settling_since
            if (now - self.last_command < SETTLE_QUIET and settling < SETTLE_MAX) or not (
                    self.node.listening() or settling > LISTEN_MAX):
                return self._pause(self.settle)
            if not self.in_loop:
                self.in_loop = self.commanded = True
                self.answers = 0
        elif not self.commanded:   # held at t = 0 for the first commander
            return self._pause(self.settle)
        self.settling_since = None
        self.step()

    def step(self) -> None:
        """
        Advance one period, publish ``/clock`` and the sample.

        Then wait for the command that answers it.
        """
        if not self.may_step():
            self.kick.cancel()
            return
        s = self.sample()
        t = stamp(s.t)
        self.clock_msg.clock = t
        self.clock_pub.publish(self.clock_msg)
        self.node.publish_sample(s, t)
        commander = self.node.commanders() > 0
        if commander and self.in_loop:
            self.kick.cancel()
            self.awaiting = True
            self.waited_since = time.monotonic()
        elif commander:   # a new one: into the loop first (_free_step)
            self._pause(self.settle)
        elif self.REST is not None and time.monotonic() >= self.burst_end:
            self._pause(self.rest)
        else:
            self._run()

    def _watchdog(self) -> None:
        others = publishers_of(self.node, '/clock',
                               but=(self.node.get_name(), self.node.get_namespace()))
        if others and not self.clock_fault:
            why = (
                f'another node publishes /clock ({", ".join(others)}): sim time jumps between two '
                'clocks; '
                f'run each lockstep rig on its own ROS_DOMAIN_ID'
            )
            self.node.get_logger().warning(why)
            self.clock_fault = {'clock': (WARN, why)}
        elif not others:
            self.clock_fault = {}
        if not self.awaiting:
            return
        now = time.monotonic()
        if (self.answers == 0 and now - max(self.waited_since, self.resent) > RESEND
                and self.node.commanders() > 0):
            # the first sample to a new commander can be lost (a best-effort reader that has not
            # matched the rig's writer yet drops it) and would be waited on for ever; a
            # commander that had it takes the resend as handled (the same stamp)
            self.resent = now
            self.clock_pub.publish(self.clock_msg)
            self.node.republish()
        if now - self.waited_since <= LOCKSTEP_WAIT:
            return
        if self.node.commanders() > 0:
            # a commander that is there answers, however long it is busy (a fit, say): a rig that
            # ran on would feed it samples it never saw, and the run would differ from the last
            if not self.waiting_told:
                self.node.get_logger().info(
                    f'sample {self.node.samples} waits on its effort_command longer than '
                    f'{LOCKSTEP_WAIT} s: a lockstep rig waits for a commander that is there')
                self.waiting_told = True
            return
        self.node.get_logger().warn(
            f'the commander went before it answered sample {self.node.samples}: running free '
            'until another one comes')
        self.awaiting = self.in_loop = False
        self._run()


class Hardware(RosTime):
    """
    A hardware backend that samples on its own clock.

    The node answers each sample and each command.

    The backend's thread (samples) and the executor (commands, e-stop, the
    health check) both write to the device: each write decides the force and
    writes it under ``lock``, so the last write is always the newest decision
    (an e-stop's zero is never overtaken by a force decided before it). An
    exception from the backend is an ERROR with zero force, never a dead node.
    """

    def __init__(self, node, cfg: RigConfig, backend):
        self.node = node
        self.backend = backend
        self.lock = threading.RLock()
        self.priority = cfg.loop_priority
        self.thread_scheduling = ''  # what the backend's sampling thread got, once it sampled
        self.failure = ''                  # the last exception from the backend, if any
        self.guard = ActuatorGuard(cfg.limits, cfg.command_timeout)
        self.timing = LoopTiming(cfg.dt)
        self.applied = 0.0
        self.last: Sample | None = None   # the newest sample
        self.last_faults: dict = {}
        self.current: dict = {}            # the backend's conditions at its last check
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(HEALTH_PERIOD, self._health, clock=steady)

    def begin(self) -> None:
        """
        Start the backend once the node is complete.

        Its thread hands over samples from now on.
        """
        self.backend.start(self._on_sample)

    @property
    def position(self) -> float:
        return self.last.position if self.last is not None else float('nan')

    def configure(self, cfg: RigConfig, params=None) -> None:
        self.backend.configure(cfg, params)
        self.guard.configure(cfg.limits, cfg.command_timeout)

    def faults(self) -> dict:
        return {**self.current, 'backend': (ERROR, self.failure)} if self.failure else self.current

    def command(self) -> None:
        self.timing.command()
        self._write()

    def drive_changed(self) -> None:
        self._write()

    def commanders_changed(self) -> None:
        """Nothing to do: the device answers whoever commands."""

    def estop(self) -> None:
        self._write()

    def reset(self) -> str:
        self.guard.reset()
        self.failure = ''
        return 'latch cleared'

    def scheduling(self) -> str:
        return f'backend thread, {self.thread_scheduling or "not sampling yet"}'

    def close(self) -> None:
        self.backend.close()

    def _on_sample(self, s: Sample) -> None:
        """Answer and publish a new sample from the device (on the backend's thread)."""
        if not self.thread_scheduling:   # the first sample: the thread that samples is known now
            self.thread_scheduling = raise_priority(self.priority)
        with self.lock:
            self.timing.tick()
            self.last = s
            self.node.samples += 1
            self._write()
            try:
                self.node.publish_sample(s, self.header())
            except (
                Exception
            ) as e:  # at shutdown the context may go first: the sample is lost, not the thread
                self._failed('publishing a sample', e)
            self.timing.published()
            self.node.feed()

    def _write(self, faults: dict | None = None) -> None:
        """Write the guarded force and drive speed; zero while the backend reports an ERROR."""
        with self.lock:
            try:
                self.current = self.backend.faults() if faults is None else faults
                x = self.last.position if self.last is not None else 0.0
                now = self.now()
                u, vd = self.guard.effort(x, now), self.guard.drive_velocity(
                    self.node.drive_speed, x
                )
                if self.failure or any(level >= ERROR for level, _ in self.current.values()):
                    u = vd = 0.0
                self.applied = u
                self.backend.write(u, vd, enable=not self.guard.estop)
            except Exception as e:
                self._failed('writing to the device', e)
                self.applied = 0.0
                try:
                    self.backend.write(0.0, 0.0, enable=False)
                except Exception:   # the device is unreachable: its own watchdog zeroes the force
                    pass

    def _failed(self, doing: str, e: Exception) -> None:
        self.failure = f'backend error {doing}: {type(e).__name__}: {e}: zero force'
        self.node.get_logger().error(self.failure, throttle_duration_sec=1.0)

    def _health(self) -> None:
        """Zero force and a prompt ERROR when the link fails between samples."""
        try:
            self.current = self.backend.faults()
        except Exception as e:
            self._failed('checking the device', e)
        faults = self.faults()
        if any(level >= ERROR for level, _ in faults.values()):
            self._write(faults)
        if faults != self.last_faults:
            self.last_faults = faults
            for level, message in faults.values():
                if level >= ERROR:
                    self.node.get_logger().error(message, throttle_duration_sec=1.0)
        # due against what the last status said: a fault that cleared and came back between two
        # checks is news too (comparing with the last check missed it, and the status waited 0.5 s)
        self.node.publish_diagnostics()
