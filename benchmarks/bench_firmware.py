"""`cdm simulate --sample-time` and `cdm export` as multiples of one `cdm design`, timed side by side.

Each command runs in a fresh process, start-up included, on specs/measured-drive.yaml at a
sample time of 1e-4 s (8,534 samples for simulate, 6,170 for the export's test vectors); the
cases are interleaved run by run, so that machine noise hits them alike, and the ratio of
medians to `cdm design` is printed with its target.

    python benchmarks/bench_firmware.py [--runs 7]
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
SPEC = str(ROOT / "specs" / "measured-drive.yaml")


def cases(folder: str) -> dict[str, tuple[list[str], float | None]]:
    """name -> (arguments, target ratio to cdm design)."""
    header, vectors = str(Path(folder) / "speed_ctrl.h"), str(Path(folder) / "vectors.csv")
    return {
        "design": (["design", SPEC, "-f", "json"], None),
        "simulate --sample-time": (["simulate", SPEC, "--sample-time", "1e-4", "-f", "json"], 2.0),
        "export": (["export", SPEC, "--sample-time", "1e-4", "-o", header], 1.5),
        "export --test-vectors": (
            ["export", SPEC, "--sample-time", "1e-4", "-o", header, "--test-vectors", vectors],
            1.5,
        ),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    base = [sys.executable, "-m", "cdm_cli"]  # this checkout (run from its root), not a `cdm` on the PATH
    with tempfile.TemporaryDirectory() as folder:
        table = cases(folder)
        times: dict[str, list[float]] = {n: [] for n in table}
        for _ in range(args.runs):
            for name, (arguments, _) in table.items():
                start = time.perf_counter()
                subprocess.run(
                    base + arguments, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True
                )
                times[name].append(time.perf_counter() - start)
    design = statistics.median(times["design"])
    print(f"{'command':<24} {'median s':>9} {'x design':>9} {'target':>7}   ({args.runs} interleaved runs)")
    for name, (_, target) in table.items():
        median = statistics.median(times[name])
        verdict = "" if target is None else ("met" if median / design <= target else "NOT met")
        print(
            f"{name:<24} {median:>9.3f} {median / design:>9.2f} {'' if target is None else f'<= {target:g}':>7}"
            f"   {verdict}"
        )


if __name__ == "__main__":
    main()
