"""Wall time of `cdm reproduce paper000` beside `cdm design`, in one run, and their ratio.

Both run as whole commands in fresh processes (start-up included), alternately,
so that a noisy machine slows both alike. The target is a ratio of at most 15.

    python benchmarks/bench_reproduce.py [--runs 5]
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
SPEC = ROOT / "specs" / "paper-q08.yaml"


def _time(command: list[str]) -> float:
    # This checkout's package, whatever `cdm` is installed.
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    start = time.perf_counter()
    subprocess.run(command, cwd=ROOT, env=env, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    runs = parser.parse_args().runs
    cdm = [sys.executable, "-m", "cdm_cli"]
    design, reproduce = [], []
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(runs):
            design.append(_time(cdm + ["design", str(SPEC), "--format", "json"]))
            reproduce.append(_time(cdm + ["reproduce", "paper000", "-o", folder]))
    print(f"{'command':<40} {'median':>8} {'fastest':>8}")
    for name, times in (
        ("cdm design specs/paper-q08.yaml -f json", design),
        ("cdm reproduce paper000 -o DIR", reproduce),
    ):
        print(f"{name:<40} {statistics.median(times):7.2f}s {min(times):7.2f}s")
    ratio = statistics.median(reproduce) / statistics.median(design)
    print(
        f"ratio of the medians: {ratio:.1f}x (target: at most 15x); of the fastest: {min(reproduce) / min(design):.1f}x"
    )


if __name__ == "__main__":
    main()
