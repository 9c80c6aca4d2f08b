"""Wall time of whole `cdm` commands, as a user sees them (start-up included).

Runs each command several times in fresh processes and prints the median and
the fastest run. Beside `cdm design` it times the script a user would write
instead with python-control (import, build the loop, control.margin and
control.step_info), so the two can be compared as a ratio within one run.

    python benchmarks/bench_startup.py [--runs 15]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "benchmark-drive.yaml"

BASELINE = """
import control, numpy as np
q, g = 0.6259351620947631, (2.5, 2, 2, 2)
tau = (q*2*4*4*6.25/2*(1-np.sqrt(1-0.25/q)))**0.5
a0 = (1-q)/(tau**2/g[0]-tau**4/(g[2]*g[1]**2*g[0]**3)-1)
a = [a0*tau**5/(g[3]*g[2]**2*g[1]**3*g[0]**4), a0*tau**4/(g[2]*g[1]**2*g[0]**3), 0, 0, a0*tau, a0]
Ki, Kp, Kd, Td = a0, a0*tau, a[1]-q, a[0]/q
L = control.tf([1, 0, 1], [q, 0, 1, 0]) * control.tf([Kd, Kp, Ki], [Td, 1, 0])
control.margin(L)
cl = control.feedback(L, 1)
control.step_info(control.tf([Ki], 1) * control.tf([1], cl.den[0][0]))
"""


def _time(command: list[str], runs: int) -> list[float]:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(command, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
        times.append(time.perf_counter() - start)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15)
    runs = parser.parse_args().runs
    base = [sys.executable, "-m", "cdm_cli"]  # this checkout (run from its root), not a `cdm` on the PATH
    cases = {
        "cdm --help": base + ["--help"],
        "cdm design (json)": base + ["design", str(SPEC), "--format", "json"],
        "cdm design (table)": base + ["design", str(SPEC)],
        "python-control script": [sys.executable, "-c", BASELINE],
        "python -c pass": [sys.executable, "-c", "pass"],
    }
    results = {}
    # Interleave the cases run by run so that machine noise hits them alike.
    for name in cases:
        results[name] = []
    for _ in range(runs):
        for name, command in cases.items():
            results[name] += _time(command, 1)
    print(f"{'command':<24} {'median s':>9} {'fastest s':>10}   ({runs} runs each)")
    for name, times in results.items():
        print(f"{name:<24} {statistics.median(times):>9.3f} {min(times):>10.3f}")
    ratio = statistics.median(results["python-control script"]) / statistics.median(results["cdm design (json)"])
    print(f"python-control script / cdm design: {ratio:.1f}x")


if __name__ == "__main__":
    main()
