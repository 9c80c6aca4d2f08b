"""Wall time of `cdm solve` on the several-output and parametric specs, beside `cdm design`, in one run.

Each command runs as a whole process, start-up included, alternately with the
others so that the machine's load falls on all of them alike. The target is
that solving any of these specs takes at most 1.5 times `cdm design`.

    python benchmarks/bench_general.py [--runs 9]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

SPECS = Path(__file__).resolve().parent.parent / "specs"
COMMANDS = {
    "cdm design specs/paper-q06.yaml": ["design", str(SPECS / "paper-q06.yaml")],
    "cdm solve specs/cart-pole-solve.yaml (2 outputs)": ["solve", str(SPECS / "cart-pole-solve.yaml")],
    "cdm solve specs/acc-benchmark.yaml (parametric)": ["solve", str(SPECS / "acc-benchmark.yaml")],
    "cdm solve specs/target-polynomial-solve.yaml": ["solve", str(SPECS / "target-polynomial-solve.yaml")],
}


def _once(arguments: list[str]) -> float:
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "cdm_cli", *arguments, "--format", "json"],
        capture_output=True,
        text=True,
        cwd=SPECS.parent,
    )
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(arguments)} failed: {done.stderr}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=9)
    runs = parser.parse_args().runs
    times: dict[str, list[float]] = {name: [] for name in COMMANDS}
    for _ in range(runs):
        for name, arguments in COMMANDS.items():
            times[name].append(_once(arguments))
    base = statistics.median(times[next(iter(COMMANDS))])
    print(f"{'command':<52} {'median s':>9} {'fastest s':>10} {'ratio':>7}   ({runs} runs each, alternating)")
    for name, values in times.items():
        print(
            f"{name:<52} {statistics.median(values):>9.3f} {min(values):>10.3f} "
            f"{statistics.median(values) / base:>6.2f}x"
        )


if __name__ == "__main__":
    main()
