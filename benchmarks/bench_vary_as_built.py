"""`cdm vary` Monte-Carlo on a drive with torque lag and delay, beside `cdm design` of the same spec,
in one run: the time ratio (target: 10,000 samples within 40 times one design) and the peak memory
of a long streamed run (target: 100,000 samples within 400 MiB); with --sample-time T also
`cdm vary --sample-time T` (the sampled controller on every drive as built besides) beside
`cdm design --sample-time T`, for which no target is stated: the ratio and the time per drive.

    python benchmarks/bench_vary_as_built.py [--samples 10000] [--memory-samples 100000] [--runs 3]
        [--sample-time 1e-4 --sampled-samples 1000]

Every drive of the run is computed twice: the ideal plant (9) of its mechanics and the drive as
built (damping, torque lag, the delay exact in the margins). The time per drive as built is
(vary - design) / samples: both loops of a row and the command's start-up (one design) taken off.
With fewer samples than 10,000 the ratio is also given scaled to 10,000 (start-up once, the rows in
proportion). The rows are streamed block by block, so the peak memory is that of one block.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASE = [sys.executable, "-m", "cdm_cli"]  # this checkout, never another `cdm` on the PATH
SPEC = "specs/measured-drive.yaml"  # cs 0.05 N m s/rad, torque lag 0.5 ms, delay 0.2 ms
VARY = [
    "vary",
    SPEC,
    "--param",
    "Jl=normal:10%",
    "--param",
    "delay_s=-50%:+50%",
    "--param",
    "torque_lag_s=-30%:+30%",
    "--seed",
    "1",
    "-f",
    "csv",
    "-o",
    os.devnull,
]


def _once(arguments: list[str]) -> tuple[float, float]:
    """Wall time in s and peak resident memory in MiB of one whole command."""
    start = time.perf_counter()
    process = subprocess.Popen(BASE + arguments, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    _, _, usage = os.wait4(process.pid, 0)
    return time.perf_counter() - start, usage.ru_maxrss / 1024  # ru_maxrss is in KiB on Linux


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000)
    parser.add_argument("--memory-samples", type=int, default=100_000, help="0 skips the memory run")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--sample-time", type=float, default=None, help="also the sampled rows, e.g. 1e-4")
    parser.add_argument("--sampled-samples", type=int, default=1000, help="samples of the sampled run")
    args = parser.parse_args()
    design = ["design", SPEC, "-f", "json"]
    sampled = [] if args.sample_time is None else ["--sample-time", repr(args.sample_time)]
    base, varied, sampled_base, sampled_varied = [], [], [], []
    for _ in range(args.runs):  # interleaved, so that a busy spell slows both alike
        base.append(_once(design)[0])
        varied.append(_once(VARY + ["--samples", str(args.samples)])[0])
        if sampled:
            sampled_base.append(_once(design + sampled)[0])
            sampled_varied.append(_once(VARY + ["--samples", str(args.sampled_samples)] + sampled)[0])
    start, total = statistics.median(base), statistics.median(varied)
    each = (total - start) / args.samples
    ratio = total / start
    verdict = ("met" if ratio <= 40 else "not met") if args.samples == 10_000 else "scaled to 10,000: "
    if args.samples != 10_000:  # the start-up once, the rest in proportion
        verdict += f"{(start + each * 10_000) / start:.1f} x"
    print(
        f"cdm design {start:.3f} s; cdm vary --samples {args.samples} {total:.2f} s: {ratio:.1f} x design "
        f"(target <= 40 x for 10,000: {verdict}); {each * 1e3:.2f} ms per drive (ideal and as built)"
    )
    if sampled:
        start, total = statistics.median(sampled_base), statistics.median(sampled_varied)
        each = (total - start) / args.sampled_samples
        print(
            f"cdm design --sample-time {args.sample_time:g} {start:.3f} s; cdm vary --samples "
            f"{args.sampled_samples} --sample-time {args.sample_time:g} {total:.2f} s: {total / start:.1f} x design "
            f"(no target); {each * 1e3:.2f} ms per drive (ideal, as built and sampled); scaled to 10,000: "
            f"{(start + each * 10_000) / start:.0f} x"
        )
    if args.memory_samples:
        elapsed, peak = _once(VARY + ["--samples", str(args.memory_samples)])
        print(
            f"cdm vary --samples {args.memory_samples}: {elapsed:.0f} s, peak memory {peak:.0f} MiB "
            f"(target <= 400 MiB: {'met' if peak <= 400 else 'not met'})"
        )


if __name__ == "__main__":
    main()
