"""train.py's speed under each thread setting, alone and beside other CPU-bound processes.

Runs the default command (``zoo_configs/td3.yml``, DRAG) made short — ``-n`` steps, the first
phase at ``learning_starts``, a phase every ``--phase-every`` steps with ``--epochs`` epochs, no
evaluation — once per thread setting, first alone, then with ``--load`` busy processes (a
``while True`` loop each) on the machine. Prints steps/s (train.py's own summary line: the whole
``learn()``, phases included) and each setting's ratio to ``--num-threads 1 --phase-threads 1``
(the default) in the same mode.

    python benchmarks/threads.py                 # ~12 min on 2 cores
    python benchmarks/threads.py --load 1 2 --steps 3000
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SETTINGS = {
    "--phase-threads 2 (agent 1)": ["--phase-threads", "2"],
    "--num-threads 1 --phase-threads 1": ["--num-threads", "1", "--phase-threads", "1"],
    "--num-threads 2 (2 everywhere)": ["--num-threads", "2"],
}
SUMMARY = re.compile(r"This session: (\d+) env steps in ([\d.]+) s")


def run_once(flags: list[str], args: argparse.Namespace, folder: Path) -> float:
    """steps/s of one short train.py run."""
    command = [
        sys.executable, str(REPO / "train.py"), "--method", args.method, "-n", str(args.steps), "--seed", "0",
        "-f", str(folder), "--eval-freq", "-1", "--verbose", "0", *flags,
        "-params", f"learning_starts:{args.learning_starts}", f"representation_schedule.every:{args.phase_every}",
        f"representation.n_epochs:{args.epochs}",
    ]  # fmt: skip
    out = subprocess.run(command, cwd=REPO, capture_output=True, text=True, check=True)
    summary = SUMMARY.search(out.stdout)
    assert summary is not None, f"train.py printed no summary line:\n{out.stdout[-2000:]}"
    steps, seconds = summary.groups()
    return int(steps) / float(seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--method", default="drag")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--learning-starts", type=int, default=500)
    parser.add_argument("--phase-every", type=int, default=750)
    parser.add_argument("--epochs", type=int, default=4)
    parser.add_argument(
        "--load", type=int, nargs="+", default=[1], help="busy processes beside the run (0 = alone is always measured)"
    )
    args = parser.parse_args()
    results: dict[tuple[int, str], float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for load in [0, *args.load]:
            busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(load)]
            try:
                time.sleep(2 if load else 0)
                for name, flags in SETTINGS.items():
                    results[load, name] = rate = run_once(flags, args, Path(tmp) / f"{load}_{len(results)}")
                    print(f"load {load}  {name:38s} {rate:6.1f} steps/s", flush=True)
            finally:
                for process in busy:
                    process.kill()
    reference = "--num-threads 1 --phase-threads 1"
    print(
        f"\n{args.steps} steps ({args.method}), learning_starts {args.learning_starts}, a phase every "
        f"{args.phase_every} steps ({args.epochs} epochs), no evaluation"
    )
    print(f"{'busy processes':>14s}  {'setting':38s} {'steps/s':>8s} {'vs 1/1':>7s}")
    for (load, name), rate in results.items():
        print(f"{load:14d}  {name:38s} {rate:8.1f} {rate / results[load, reference]:7.2f}")


if __name__ == "__main__":
    main()
