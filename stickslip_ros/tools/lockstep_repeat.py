"""
The same lockstep identification again and again, to see whether the file is the same each time.

``python -m stickslip_ros.tools.lockstep_repeat --runs 20`` (``bench/``): per run, as the
README starts them, ``rig_node --params-file config/rig.yaml -p lockstep:=true`` (with
``--rig`` overrides: by default a rig no test uses, 3.3 kg on 15 kN/m) and ``identification_node
-p use_sim_time:=true -p autostart:=true -p exit_when_done:=true`` (given the rig's ``belt.*``
as known, a data sheet's), the identification started a random 0-1 s after the rig; the second
half of the runs with both cores kept busy by two spinning processes. Prints each run's outcome
and wall time, and whether every file is the same byte for byte; exit 1 if a run failed or the
files differ.
"""

from __future__ import annotations

import argparse
import hashlib
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CONFIG = Path(__file__).resolve().parents[2] / 'config'
RIG = ('carriage.mass:=3.3', 'belt.stiffness:=15000.0')
SPIN = 'while True: pass'


def run_once(out: Path, rig: tuple[str, ...], delay: float, limit: float = 900.0) -> tuple:
    """Run rig + identification once; (exit code, wall s, the identification's last line)."""
    args = [sys.executable, '-m', 'stickslip_ros.ros.rig_node', '--ros-args', '--params-file',
            str(CONFIG / 'rig.yaml'), '-p', 'lockstep:=true']
    for p in rig:
        args += ['-p', p]
    started = time.monotonic()
    rig_proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(delay)
    # the belt's stiffness and damping as known, as a lab gives its data sheet
    knowns = [a for p in rig if p.startswith('belt.') for a in ('-p', p)]
    ident = subprocess.Popen(
        [sys.executable, '-m', 'stickslip_ros.ros.identification_node', '--ros-args', '-p',
         'use_sim_time:=true', '-p', 'autostart:=true', '-p', 'exit_when_done:=true', '-p',
         f'output:={out}', *knowns], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        text=True)
    try:
        _, err = ident.communicate(timeout=limit)
    except subprocess.TimeoutExpired:
        ident.kill()
        _, err = ident.communicate()
    finally:
        rig_proc.terminate()
        try:
            rig_proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            rig_proc.kill()
    lines = [line for line in err.splitlines() if '[identification]' in line]
    return ident.returncode, time.monotonic() - started, lines[-1] if lines else err[-300:]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=20)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--rig', nargs='*', default=list(RIG),
                        help='rig_node parameter overrides, name:=value')
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    digests, failed = {}, 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            busy = i >= args.runs // 2
            spinners = [subprocess.Popen([sys.executable, '-c', SPIN]) for _ in range(2 * busy)]
            try:
                out = Path(tmp) / f'run_{i:02d}.yaml'
                code, wall, last = run_once(out, tuple(args.rig), rng.uniform(0.0, 1.0))
            finally:
                for s in spinners:
                    s.kill()
                    s.wait()
            digest = hashlib.sha256(out.read_bytes()).hexdigest()[:12] if out.exists() else '-'
            digests.setdefault(digest, []).append(i + 1)
            failed += code != 0
            print(f'{i + 1:2d} {"busy " if busy else "quiet"} exit {code} {wall:6.1f} s  file '
                  f'{digest}  {last.split("]: ")[-1][:100]}', flush=True)
    same = len(digests) == 1 and '-' not in digests
    print(f'{args.runs - failed}/{args.runs} runs complete; {len(digests)} distinct parameter '
          f'file(s): ' + ', '.join(f'{d} in runs {v}' for d, v in digests.items()))
    return 0 if same and not failed else 1


if __name__ == '__main__':
    sys.exit(main())
