"""`cdm vary -f html` and `cdm vary --plot` as multiples of `cdm vary -f json`, timed side by side.

Each command runs in a fresh process, start-up included; the cases are interleaved run by run, so
that machine noise hits them alike, and the ratio of the medians is printed. The run is the
Monte-Carlo of docs/robustness.md over the tolerances of specs/drive-as-built.yaml.

    python benchmarks/bench_vary_page.py [--runs 5] [--samples 300]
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--samples", type=int, default=300)
    args = parser.parse_args()
    base = [sys.executable, "-m", "cdm_cli"]  # this checkout (run from its root), not a `cdm` on the PATH
    run = ["vary", str(ROOT / "specs" / "drive-as-built.yaml"), "--param", "Jl=normal:10%"]
    run += ["--param", "delay_s=0:+100%", "--samples", str(args.samples), "--seed", "7"]
    print(f"{'case':<8} {'median s':>9} {'ratio':>7}   ({args.runs} interleaved runs, {args.samples} drives)")
    with tempfile.TemporaryDirectory() as folder:
        cases = {
            "json": [*run, "-f", "json", "-o", str(Path(folder) / "vary.json")],
            "html": [*run, "-f", "html", "-o", str(Path(folder) / "vary.html")],
            "plot": [*run, "-f", "json", "-o", str(Path(folder) / "v.json"), "--plot", str(Path(folder) / "v.png")],
        }
        times: dict[str, list[float]] = {name: [] for name in cases}
        for _ in range(args.runs):
            for name, arguments in cases.items():
                start = time.perf_counter()
                subprocess.run(base + arguments, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                times[name].append(time.perf_counter() - start)
    medians = {name: statistics.median(values) for name, values in times.items()}
    for name in cases:
        ratio = "" if name == "json" else f"{medians[name] / medians['json']:.2f}"
        print(f"{name:<8} {medians[name]:>9.3f} {ratio:>7}")


if __name__ == "__main__":
    main()
