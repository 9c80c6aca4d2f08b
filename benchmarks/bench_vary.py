"""`cdm vary` per variation: a drive spec (margins, both step responses and the load-step peak of
the drive as built) and a loop spec (the ACC benchmark), each beside `cdm design`, interleaved.

    python benchmarks/bench_vary.py [--points 1000] [--runs 3]

Prints the median whole-command times (start-up included), the time per variation once the
start-up (one `cdm design`) is taken off, and how long the documented maximum of 10,000
variations would take at that rate.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASE = [sys.executable, "-m", "cdm_cli"]  # this checkout, never another `cdm` on the PATH
CASES = {
    "drive (benchmark-drive, Ks -20..+20 %)": [
        "vary",
        "specs/benchmark-drive.yaml",
        "--param",
        "Ks",
        "--from",
        "-20%",
        "--to",
        "+20%",
    ],
    "loop (ACC benchmark, k -50..+100 %)": [
        "vary",
        "specs/acc-benchmark-loop.yaml",
        "--param",
        "k",
        "--from",
        "-50%",
        "--to",
        "+100%",
    ],
}


def _once(arguments: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(BASE + arguments, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1000)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    design = ["design", "specs/benchmark-drive.yaml", "-f", "json"]
    for name, case in CASES.items():
        command = case + ["--points", str(args.points), "-f", "csv"]
        base, varied = [], []
        for _ in range(args.runs):
            base.append(_once(design))
            varied.append(_once(command))
        start, total = statistics.median(base), statistics.median(varied)
        each = (total - start) / args.points
        print(
            f"{name}: {args.points} variations {total:.2f} s, cdm design {start:.3f} s; "
            f"{each * 1e3:.2f} ms per variation, 10,000 in about {start + each * 10_000:.0f} s"
        )


if __name__ == "__main__":
    main()
