"""`cdm tune` on a drive as built (torque lag and delay) as a multiple of `cdm design` of the same spec.

Both commands run in fresh processes, start-up included, interleaved run by run so that
machine noise hits them alike; the ratio of the medians is printed beside the target
(tune <= 3 x design). The spec is specs/measured-drive.yaml (shaft damping, a 0.5 ms
torque lag, a 0.2 ms measurement delay), on which tune ranks every candidate on the drive
as built and checks the best exactly. `fastest-free` has no phase-margin or Ms limit, so the fastest
designs lie at the lower end of tau, where the derivative filter is fastest and some of them cannot be
checked exactly (they are passed over).

    python benchmarks/bench_tune_as_built.py [--runs 7]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPEC = str(ROOT / "specs" / "measured-drive.yaml")
CASES = {
    "design": ["design", SPEC, "-f", "json"],
    "tune": ["tune", SPEC, "-f", "json"],
    "tune-fastest": ["tune", SPEC, "--objective", "fastest", "--phase-margin-min", "30", "-f", "json"],
    "fastest-free": ["tune", SPEC, "--objective", "fastest", "-f", "json"],  # no limits: tau_min's edge
}
TARGET = 3.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    base = [sys.executable, "-m", "cdm_cli"]  # this checkout (run from its root)
    times: dict[str, list[float]] = {name: [] for name in CASES}
    for _ in range(args.runs):
        for name, arguments in CASES.items():
            start = time.perf_counter()
            done = subprocess.run(base + arguments, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            times[name].append(time.perf_counter() - start)
            if done.returncode not in (0, 1):
                sys.exit(f"{name} exited {done.returncode}")
    design = statistics.median(times["design"])
    print(
        f"{'command':<13} {'median s':>9} {'x design':>9} {'target':>7}   ({args.runs} interleaved runs, {Path(SPEC).name})"
    )
    for name in CASES:
        median = statistics.median(times[name])
        target = None if name == "design" else TARGET
        verdict = "" if target is None else ("met" if median / design <= target else "NOT met")
        print(
            f"{name:<13} {median:>9.3f} {median / design:>9.2f} {'' if target is None else f'<= {target:g}':>7}   {verdict}"
        )


if __name__ == "__main__":
    main()
