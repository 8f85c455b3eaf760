"""
An emulator of the serial I/O board.

The simulated plant behind protocol version 1, on a pseudo-terminal.

    python -m stickslip_ros.backends.serial.emulator --link /tmp/rig-board [--params-file
    config/rig.yaml] rig_node --ros-args -p backend:=serial -p serial.port:=/tmp/rig-board

It opens a pty, links its device to ``--link`` (so the port keeps its name
when the emulator restarts), and plays the board in real time at the rig's
``rate_hz``: each period it applies the latest COMMAND, steps the simulated
plant and sends a SAMPLE (transducer counts, accelerometer, applied force).
Its watchdog holds zero force when no COMMAND or HEARTBEAT came for
``--watchdog`` s. Faults on demand: ``--corrupt P`` spoils that share of the
frames it sends (between ``--corrupt-from`` and ``--corrupt-until`` s),
``--stall-at T --stall-for D`` stops sending for D s at T s, ``--vanish-at T``
closes the port and exits at T s. With ``--faults-on-signal`` those times count
from the emulator's first SIGUSR1 instead of its start (no fault before it): a
test injects the fault once the host is up and commanding, not after a guess.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import signal
import sys
import time
import tty
from pathlib import Path

from ...params import iter_specs
from ...rig.config import RigConfig
from ...rig.sim import SimRig
from . import protocol as proto


class Board:
    """
    The board's logic, one period at a time (no I/O): commands in, SAMPLE frames out.

    The simulated rig's own sample step, guard included; the guard's command
    timeout is the board's watchdog, restarted by every COMMAND and HEARTBEAT.
    """

    def __init__(self, cfg: RigConfig, watchdog: float = 0.1):
        self.cfg = cfg
        self.sim = SimRig(cfg.with_changes({'command_timeout': watchdog}))
        self.parser = proto.Parser()
        self.watchdog = watchdog
        self.command = proto.Command(0.0, 0.0, False)
        self.heard = -1e9     # board time of the last COMMAND or HEARTBEAT, s
        self.seq = 0
        self.k = 0

    def hello(self) -> bytes:
        self.seq += 1
        count_nm = int(round(self.cfg.sensor.position_resolution * 1e9))
        return proto.Frame(
            proto.HELLO, self.seq, (proto.VERSION, int(self.cfg.rate_hz), count_nm)
        ).encode()

    def receive(self, data: bytes) -> None:
        for msg in self.parser.feed(data):
            self.heard = self.k * self.cfg.dt
            if isinstance(msg, proto.Command):
                self.command = msg
            c = self.command
            self.sim.command(c.effort if c.enable else 0.0, self.heard)

    def step(self) -> bytes:
        """Apply the command for this period, advance the plant, return the SAMPLE frame."""
        t = self.k * self.cfg.dt
        tripped = t - self.heard > self.watchdog
        c = self.command
        s = self.sim.step(c.drive_velocity if c.enable and not tripped else 0.0, t)
        self.k += 1
        self.seq += 1
        count = self.cfg.sensor.position_resolution
        status = (proto.ENABLED if c.enable else 0) | (proto.WATCHDOG if tripped else 0)
        return proto.Frame(
            proto.SAMPLE,
            self.seq,
            (
                int(round(s.t * 1e6)),
                int(round(s.position / count)),
                int(round(s.drive_position / count)),
                float(s.acceleration),
                float(self.sim.applied),
                float(self.sim.plant.state.vd),
                status,
            ),
        ).encode()


def corrupt(frame: bytes, rng: random.Random) -> bytes:
    """Return the frame with one payload byte flipped (its CRC then fails)."""
    b = bytearray(frame)
    i = rng.randrange(7, len(b) - 2)
    b[i] ^= 0xFF
    return bytes(b)


def serve(
    board: Board,
    link: Path,
    seconds: float,
    corrupt_share: float = 0.0,
    corrupt_from: float = 0.0,
    corrupt_until: float = float('inf'),
    stall_at: float = -1.0,
    stall_for: float = 0.0,
    vanish_at: float = -1.0,
    seed: int = 0,
    faults_on_signal: bool = False,
) -> None:
    """
    Play the board on a new pty linked at ``link`` for ``seconds`` (inf: until killed).

    The fault times are s of board time from its start, or from the first SIGUSR1 with
    ``faults_on_signal``.
    """
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    if link.is_symlink() or link.exists():
        link.unlink()
    link.symlink_to(os.ttyname(slave))
    rng = random.Random(seed)
    dt = board.cfg.dt
    t0 = time.monotonic()
    next_hello = 0.0
    origin = [math.inf if faults_on_signal else 0.0]   # board time s the fault times count from

    def fault_origin(signum, frame):
        if math.isinf(origin[0]):
            origin[0] = board.k * dt
    if faults_on_signal:
        signal.signal(signal.SIGUSR1, fault_origin)
    try:
        while True:
            t = board.k * dt
            f = t - origin[0]   # s of fault time (-inf before the signal)
            if t >= seconds or (vanish_at >= 0 and f >= vanish_at):
                return
            wait = t0 + t - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            try:
                board.receive(os.read(master, 4096))
            except BlockingIOError:
                pass
            except OSError:   # nobody has the port open yet
                pass
            out = board.step()
            if t >= next_hello:
                out = board.hello() + out
                next_hello = t + 1.0
            stalled = stall_at >= 0 and stall_at <= f < stall_at + stall_for
            if stalled:
                continue
            if (
                corrupt_share
                and corrupt_from <= f < corrupt_until
                and rng.random() < corrupt_share
            ):
                out = corrupt(out, rng)
            try:
                os.write(master, out)
            except (BlockingIOError, OSError):
                pass   # the host is not reading: a real board would drop the frame too
    finally:
        if link.is_symlink():
            link.unlink()
        os.close(master)
        os.close(slave)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog='stickslip-board-emulator', description=__doc__.splitlines()[0]
    )
    ap.add_argument('--link', required=True, help='path at which to link the pty device')
    ap.add_argument(
        '--params-file', help='rig parameter file (rig: ros__parameters) for the plant'
    )
    ap.add_argument(
        '--seconds', type=float, default=float('inf'), help='run this long (default: until killed)'
    )
    ap.add_argument(
        '--watchdog', type=float, default=0.1, help='s without a command until zero force'
    )
    ap.add_argument('--corrupt', type=float, default=0.0, help='share of frames to corrupt (0..1)')
    ap.add_argument(
        '--corrupt-from', type=float, default=0.0, help='board time s from which to corrupt'
    )
    ap.add_argument(
        '--corrupt-until', type=float, default=float('inf'), help='board time s until which'
    )
    ap.add_argument(
        '--stall-at', type=float, default=-1.0, help='board time s at which to stop sending'
    )
    ap.add_argument('--stall-for', type=float, default=0.0, help='s to stay silent')
    ap.add_argument(
        '--vanish-at', type=float, default=-1.0, help='board time s at which to close the port'
    )
    ap.add_argument(
        '--faults-on-signal',
        action='store_true',
        help='count the fault times from the first SIGUSR1 (no fault before it)',
    )
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args(argv)
    cfg = RigConfig()
    if args.params_file:
        from ... import param_file

        # the backend's own groups are not the plant's
        own = {name for name, _, _ in iter_specs(cfg)} - {'backend'}
        values = {k: v for k, v in param_file.read(args.params_file, 'rig').items() if k in own}
        cfg = cfg.with_changes(values)
    board = Board(cfg, args.watchdog)
    print(f'board emulator on {args.link} at {cfg.rate_hz:g} Hz', file=sys.stderr, flush=True)
    try:
        serve(
            board,
            Path(args.link),
            args.seconds,
            args.corrupt,
            args.corrupt_from,
            args.corrupt_until,
            args.stall_at,
            args.stall_for,
            args.vanish_at,
            args.seed,
            args.faults_on_signal,
        )
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == '__main__':
    sys.exit(main())
