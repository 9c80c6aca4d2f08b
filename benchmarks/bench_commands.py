"""Whole `cdm` commands as multiples of one `cdm design`, timed side by side.

Each command runs in a fresh process, start-up included; the cases are
interleaved run by run, so that machine noise hits them alike, and the
ratio of medians to `cdm design` is printed. The targets are those of the
performance work (README, "Performance").

    python benchmarks/bench_commands.py [--runs 7] [--only tune,plot]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPEC = str(ROOT / "specs" / "benchmark-drive.yaml")


def cases(folder: str) -> dict[str, tuple[list[str], float | None]]:
    """name -> (arguments, target ratio to cdm design)."""
    return {
        "design": (["design", SPEC, "-f", "json"], None),
        "tune": (["tune", SPEC, "-f", "json"], 2.0),
        "tune-g3g4": (["tune", SPEC, "--free", "gamma3,gamma4", "-f", "json"], 5.0),
        "gamma1": (["gamma1-search", "--orders", "4-10", "-f", "json"], 2.0),
        "sample-time": (["design", SPEC, "--sample-time", "0.001", "-f", "json"], 1.5),
        "plot": (["design", SPEC, "-f", "json", "--plot", str(Path(folder) / "design.png")], 3.0),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--only", default="", help="comma-separated case names (design is always run)")
    args = parser.parse_args()
    base = [sys.executable, "-m", "cdm_cli"]  # this checkout (run from its root), not a `cdm` on the PATH
    with tempfile.TemporaryDirectory() as folder:
        table = cases(folder)
        chosen = [n for n in table if n == "design" or not args.only or n in args.only.split(",")]
        times: dict[str, list[float]] = {n: [] for n in chosen}
        for _ in range(args.runs):
            for name in chosen:
                start = time.perf_counter()
                subprocess.run(base + table[name][0], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                times[name].append(time.perf_counter() - start)
    design = statistics.median(times["design"])
    print(f"{'command':<13} {'median s':>9} {'x design':>9} {'target':>7}   ({args.runs} interleaved runs)")
    for name in chosen:
        median = statistics.median(times[name])
        target = table[name][1]
        verdict = "" if target is None else ("met" if median / design <= target else "NOT met")
        print(
            f"{name:<13} {median:>9.3f} {median / design:>9.2f} {'' if target is None else f'<= {target:g}':>7}   {verdict}"
        )


if __name__ == "__main__":
    main()
