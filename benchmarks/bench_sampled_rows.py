"""The sampled loop of one `cdm vary --sample-time` row, in-process: CPU per row of
core.drive.sampled_loop.sampled_actual with the step and load step by the loop's matrix (what the rows
use) beside the exported controller run sample by sample, on the same varied drives, in one run.

    python benchmarks/bench_sampled_rows.py [--samples 100] [--sample-time 1e-4] [--runs 3]

The drives are those of benchmarks/bench_vary_as_built.py (Jl normal 10 %, delay -50 % to +50 %,
torque lag -30 % to +30 % of specs/measured-drive.yaml). CPU time (time.process_time), the two ways
interleaved, so that a busy spell slows both alike; the median of the runs.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Literal

ROOT = Path(__file__).resolve().parent.parent
SPEC = str(ROOT / "specs" / "measured-drive.yaml")
WAYS: tuple[Literal["matrix", "exported"], ...] = ("matrix", "exported")
PARAMS = {"Jl": ("normal", 0.1), "delay_s": (-0.5, 0.5), "torque_lag_s": (-0.3, 0.3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100, help="varied drives, e.g. 100")
    parser.add_argument("--sample-time", type=float, default=1e-4, help="s, e.g. 1e-4")
    parser.add_argument("--runs", type=int, default=3, help="runs of each way, e.g. 3")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))  # this checkout, never another installed cdm_cli
    from cdm_cli.api.drive import vary_plan
    from cdm_cli.core.drive.sampled_loop import sampled_actual

    setup = vary_plan(SPEC, params=PARAMS, samples=args.samples, seed=1, sample_time=args.sample_time)
    plan = setup.plan
    plants = [row.plant for block in range(plan.blocks) for row in setup.block(block)]
    sampled = plan.sampled
    times: dict[str, list[float]] = {way: [] for way in WAYS}
    for _ in range(args.runs):
        for runs in WAYS:
            start = time.process_time()
            for plant in plants:
                sampled_actual(plant, sampled.controller, sampled.computation_delay, plan.load_torque, runs)
            times[runs].append((time.process_time() - start) / len(plants) * 1e3)
    fast, slow = statistics.median(times["matrix"]), statistics.median(times["exported"])
    print(
        f"sampled loop of a row, {len(plants)} drives, T = {args.sample_time:g} s: {fast:.2f} ms of CPU by the "
        f"loop's matrix, {slow:.2f} ms by the exported controller sample by sample ({slow / fast:.1f} x)"
    )


if __name__ == "__main__":
    main()
