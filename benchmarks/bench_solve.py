"""Wall time of `cdm solve` on a 6th-order loop, beside the same solve written with python-control objects.

The baseline is what a user of the existing toolboxes writes: build the plant
and the controller structure as `control.tf` objects, form the closed-loop
polynomial by multiplying them, and find tau by scanning the least-squares
residual of the coefficient equations and refining it with scipy (the
toolboxes' approach: a least-squares fit, which it then has to check). Both
run as whole processes, start-up included, side by side.

    python benchmarks/bench_solve.py [--runs 9]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

SPEC = Path(__file__).resolve().parent.parent / "specs" / "sixth-order-solve.yaml"

BASELINE = r"""
import numpy as np, control
from scipy.optimize import minimize_scalar
Ap = control.tf([0.25, 1, 2, 1.5, 0], [1]); Bp = control.tf([1], [1])
gamma = [2.5, 2, 2, 2, 2]
# unknowns l1, l0, k2, k1, k0: columns of the closed-loop coefficients
basis = [control.tf([0, 1, 0], [1]) * Ap, control.tf([1], [1]) * Ap,
         control.tf([1, 0, 0], [1]) * Bp, control.tf([1, 0], [1]) * Bp, Bp]
fixed = control.tf([1, 0, 0], [1]) * Ap
def coeffs(sys, n=7):
    c = np.atleast_1d(np.squeeze(sys.num[0][0])); return np.concatenate((np.zeros(n - c.size), c))[::-1]
M = np.column_stack([coeffs(b) for b in basis]); c = coeffs(fixed)
def target(tau):
    a = [1.0, tau]
    for k in range(1, 6): a.append(a[k] ** 2 / (gamma[k - 1] * a[k - 1]))
    return np.array(a)
def residual(tau):
    A = np.column_stack((M, -target(tau))); y, *_ = np.linalg.lstsq(A, -c, rcond=None)
    return np.linalg.norm(A @ y + c)
grid = np.linspace(0.5, 60, 2000); r = np.array([residual(t) for t in grid])
found = []
for k in np.nonzero((r[1:-1] < r[:-2]) & (r[1:-1] < r[2:]))[0] + 1:
    best = minimize_scalar(residual, bracket=(grid[k - 1], grid[k], grid[k + 1]), tol=1e-12)
    if best.fun < 1e-6: found.append(best.x)
print(found)
"""


def _time(command: list[str], runs: int) -> list[float]:
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True)
        times.append(time.perf_counter() - start)
        if done.returncode != 0:
            raise SystemExit(f"{command} failed: {done.stderr}")
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=9)
    runs = parser.parse_args().runs
    cdm = shutil.which("cdm")
    ours = ([cdm] if cdm else [sys.executable, "-m", "cdm_cli"]) + ["solve", str(SPEC), "--format", "json"]
    theirs = [sys.executable, "-c", BASELINE]
    results = {"cdm solve (6th order)": [], "python-control objects + least squares": []}
    for _ in range(runs):
        results["cdm solve (6th order)"] += _time(ours, 1)
        results["python-control objects + least squares"] += _time(theirs, 1)
    print(f"{'command':<42} {'median s':>9} {'fastest s':>10}   ({runs} runs each)")
    for name, times in results.items():
        print(f"{name:<42} {statistics.median(times):>9.3f} {min(times):>10.3f}")
    a, b = (statistics.median(t) for t in results.values())
    print(f"ratio: {b / a:.1f}x")
    print("baseline taus:", subprocess.run(theirs, capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
