"""The review page and the design picture as multiples of `cdm design`, timed side by side.

Each command runs in a fresh process, start-up included; the cases are interleaved run by run,
so that machine noise hits them alike, and the ratio of the medians is printed with its target:
`cdm design -f html` <= 3 x `cdm design -f json`, and `cdm design --plot` <= 3 x `cdm design`.

    python benchmarks/bench_review.py [--runs 7] [--spec specs/measured-drive.yaml]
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
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument(
        "--spec", action="append", help="spec(s) to time (default: the benchmark and the measured drive)"
    )
    args = parser.parse_args()
    specs = args.spec or [str(ROOT / "specs" / "benchmark-drive.yaml"), str(ROOT / "specs" / "measured-drive.yaml")]
    base = [sys.executable, "-m", "cdm_cli"]  # this checkout (run from its root), not a `cdm` on the PATH
    print(f"{'spec':<22} {'case':<14} {'median s':>9} {'ratio':>7} {'target':>7}   ({args.runs} interleaved runs)")
    with tempfile.TemporaryDirectory() as folder:
        for spec in specs:
            cases = {
                "json": ["design", spec, "-f", "json"],
                "table": ["design", spec, "-o", str(Path(folder) / "design.txt")],
                "html": ["design", spec, "-f", "html", "-o", str(Path(folder) / "review.html")],
                "plot": ["design", spec, "-o", str(Path(folder) / "design.txt"), "--plot", str(Path(folder) / "d.png")],
            }
            times: dict[str, list[float]] = {name: [] for name in cases}
            for _ in range(args.runs):
                for name, arguments in cases.items():
                    start = time.perf_counter()
                    subprocess.run(base + arguments, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                    times[name].append(time.perf_counter() - start)
            medians = {name: statistics.median(values) for name, values in times.items()}
            for name, against in (("json", None), ("table", None), ("html", "json"), ("plot", "table")):
                ratio = "" if against is None else f"{medians[name] / medians[against]:.2f}"
                target = "" if against is None else f"<= 3 x {against}"
                verdict = "" if against is None else ("met" if medians[name] / medians[against] <= 3 else "NOT met")
                print(f"{Path(spec).name:<22} {name:<14} {medians[name]:>9.3f} {ratio:>7} {target:>12}   {verdict}")


if __name__ == "__main__":
    main()
