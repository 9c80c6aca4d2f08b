"""Whole commands with one BLAS thread (what `cdm` sets unless the user chose) beside the same
commands with one BLAS thread per core, interleaved run by run, in fresh processes.

    python benchmarks/bench_blas_threads.py [--runs 5] [--busy 1]

Prints the median wall time of each command both ways and their ratio. The numerics work on many
small matrices, where BLAS threads gain nothing. On an idle machine the two ways take about the
same; with --busy N, N processes spin on the CPU meanwhile (another job, a test worker), and a
BLAS thread then waits for a core at every small product.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASE = [sys.executable, "-m", "cdm_cli"]  # this checkout, never another `cdm` on the PATH


def _once(arguments: list[str], threads: int) -> float:
    env = {
        **os.environ,
        **{name: str(threads) for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")},
    }
    start = time.perf_counter()
    subprocess.run(
        BASE + arguments, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT, env=env
    )
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--busy", type=int, default=0, help="processes that keep a core busy meanwhile")
    args = parser.parse_args()
    cores = len(os.sched_getaffinity(0))
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.busy)]
    try:
        _compare(args.runs, cores, args.busy)
    finally:
        for spinner in spinners:
            spinner.kill()


def _compare(runs: int, cores: int, busy: int) -> None:
    with tempfile.TemporaryDirectory() as folder:
        commands = {
            "design": ["design", "specs/benchmark-drive.yaml", "-f", "json"],
            "tune": ["tune", "specs/benchmark-drive.yaml", "-f", "json"],
            "vary (loop spec, 300 values)": [
                "vary",
                "specs/acc-benchmark-loop.yaml",
                "--param",
                "k",
                "--from",
                "-50%",
                "--to",
                "+100%",
                "-n",
                "300",
                "-f",
                "csv",
            ],
            "sweep-q, 100,000 points": [
                "sweep-q",
                "--points",
                "100000",
                "-f",
                "csv",
                "-o",
                str(Path(folder) / "sweep.csv"),
            ],
        }
        print(f"{cores} cores, {busy} busy processes beside; median of {runs} interleaved runs")
        for name, arguments in commands.items():
            one, many = [], []
            for _ in range(runs):
                one.append(_once(arguments, 1))
                many.append(_once(arguments, cores))
            a, b = statistics.median(one), statistics.median(many)
            print(f"  {name:32s} 1 BLAS thread {a:7.3f} s   {cores} BLAS threads {b:7.3f} s   ratio {b / a:5.2f}")


if __name__ == "__main__":
    main()
