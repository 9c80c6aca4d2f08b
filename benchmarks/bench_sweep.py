"""`cdm sweep-q` against the loop a user would write with python-control.

The baseline is, for each q: the closed form of the m-IPD design (32), (29),
(26), then `control.margin` on the loop (35) and `control.step_info` on the
drive and load speed responses. Both run side by side in this one process,
on the same q values; the script prints their per-point times, the ratio,
the whole-command wall time of `cdm sweep-q` with 10,000 points (start-up
included), and the largest differences of phase margin and gains.

    python benchmarks/bench_sweep.py [--points 10000] [--baseline-points 2000] [--million]

BLAS runs on one thread (as the per-point loop would on a busy machine); the
sweep core itself runs its chunks on two threads. With --million it also runs
`cdm sweep-q --points 1000000 -f csv -o FILE` beside `cdm design`, interleaved,
and prints the ratio of the medians and the peak resident memory of the sweep.
"""

from __future__ import annotations

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # this checkout's cdm_cli, not an installed one


def baseline(qs: np.ndarray, gamma=(2.5, 2.0, 2.0, 2.0)) -> dict[str, np.ndarray]:
    """The straightforward per-point loop."""
    import control

    g1, g2, g3, g4 = gamma
    out = {k: np.full(qs.size, np.nan) for k in ("Kp", "Ki", "Kd", "Td", "pm", "gm")}
    for i, q in enumerate(qs):
        bound = 4 / (g4 * g3**2 * g2)
        if q < bound:
            continue
        tau = np.sqrt(q * g4 * g3**2 * g2**2 * g1**2 / 2 * (1 - np.sqrt(1 - bound / q)))
        a0 = (1 - q) / (tau**2 / g1 - tau**4 / (g3 * g2**2 * g1**3) - 1)
        a5 = a0 * tau**5 / (g4 * g3**2 * g2**3 * g1**4)
        a4 = a0 * tau**4 / (g3 * g2**2 * g1**3)
        Kp, Ki, Kd, Td = a0 * tau, a0, a4 - q, a5 / q
        loop = control.tf([1, 0, 1], [q, 0, 1, 0]) * control.tf([Kd, Kp, Ki], [Td, 1, 0])
        gm, pm, _, _ = control.margin(loop)
        closed = np.polyadd(np.polymul([q, 0, 1, 0], [Td, 1, 0]), np.polymul([1, 0, 1], [Kd, Kp, Ki]))
        control.step_info(control.tf([Ki], closed))
        control.step_info(control.tf(np.polymul([Ki], [1, 0, 1]), closed))
        out["Kp"][i], out["Ki"][i], out["Kd"][i], out["Td"][i], out["pm"][i], out["gm"][i] = Kp, Ki, Kd, Td, pm, gm
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=10_000)
    parser.add_argument("--baseline-points", type=int, default=2_000)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--million", action="store_true", help="also the 10^6-point sweep against cdm design")
    parser.add_argument(
        "--breakdown",
        action="store_true",
        help="only the CPU time per point of each part of a sweep, and the points per second on one core",
    )
    args = parser.parse_args()
    if args.breakdown:
        breakdown()
        return

    import control  # noqa: F401  (import cost kept out of the per-point timing)

    from cdm_cli.core.drive.sweep import sweep_mipd
    from cdm_cli.core.drive.twomass import TwoMassPlant

    qs = np.linspace(0.25, 0.95, args.baseline_points)
    warnings.simplefilter("ignore")
    start, cpu = time.perf_counter(), time.process_time()
    reference = baseline(qs)
    baseline_time, baseline_cpu = time.perf_counter() - start, time.process_time() - cpu
    start, cpu = time.perf_counter(), time.process_time()
    ours = sweep_mipd(TwoMassPlant.from_q(qs), (2.5, 2.0, 2.0, 2.0))
    sweep_time, sweep_cpu = time.perf_counter() - start, time.process_time() - cpu

    per_point_base = baseline_time / qs.size
    per_point_ours = sweep_time / qs.size
    print(f"same {qs.size} q values in one process:")
    print(f"  python-control loop   {baseline_time:8.3f} s   {per_point_base * 1e3:8.4f} ms/point")
    print(f"  cdm sweep core        {sweep_time:8.3f} s   {per_point_ours * 1e3:8.4f} ms/point")
    print(f"  ratio                 {per_point_base / per_point_ours:8.1f}x")
    # CPU time of this process (both threads of the sweep core): the cost per point, which other
    # load on the machine disturbs less than the wall time.
    print(
        f"  CPU time: python-control {baseline_cpu / qs.size * 1e3:.4f} ms/point, cdm {sweep_cpu / qs.size * 1e3:.4f}"
        f" ms/point, ratio {baseline_cpu / sweep_cpu:.1f}x"
    )

    gains = max(float(np.nanmax(np.abs(getattr(ours.gains, k) / reference[k] - 1))) for k in ("Kp", "Ki", "Kd", "Td"))
    pm_difference = float(np.nanmax(np.abs(ours.phase_margin_deg - reference["pm"])))
    nonsense = int(np.sum(reference["gm"] < 1e-6))
    print(f"  largest gain difference      {gains:.2e} (relative)")
    print(f"  largest phase margin difference {pm_difference:.2e} deg")
    print(
        f"  points where control.margin reports a gain margin below 1e-6: {nonsense} (cdm: {int(np.sum(ours.gain_margin < 1e-6))})"
    )

    # This checkout (run from its root), never another `cdm` on the PATH.
    base = [sys.executable, "-m", "cdm_cli"]
    command = base + [
        "sweep-q",
        "--q-min",
        "0.25",
        "--q-max",
        "0.95",
        "--points",
        str(args.points),
        "--format",
        "csv",
        "-o",
    ]
    with tempfile.TemporaryDirectory() as folder:
        times = []
        for _ in range(args.runs):
            begin = time.perf_counter()
            subprocess.run(command + [str(Path(folder) / "sweep.csv")], check=True, cwd=ROOT)
            times.append(time.perf_counter() - begin)
    print(
        f"whole command, {args.points} points to CSV: median {statistics.median(times):.3f} s, "
        f"fastest {min(times):.3f} s ({args.runs} runs)"
    )
    print(
        f"  python-control loop for {args.points} points at the rate above: {per_point_base * args.points:.1f} s "
        f"({per_point_base * args.points / statistics.median(times):.0f}x the whole command)"
    )
    if args.million:
        million(base, max(1, args.runs // 2))


def breakdown(points: int = 100_000) -> None:
    """CPU time per point of the parts of `cdm sweep-q` (one thread, one core), and the points per
    second of `sweep_mipd` on one core: the figures behind the README's account of where the time goes."""
    from cdm_cli.core.drive import sweep
    from cdm_cli.core.drive.twomass import (
        TwoMassPlant,
        characteristic_coefficients_rows,
        gains_from_coefficients,
        loop_polynomial_rows,
    )
    from cdm_cli.core.numerics.margins import loop_margins_rows
    from cdm_cli.core.poly.ratios import coefficients_from_ratios
    from cdm_cli.core.response import StepResponse, family_step_metrics
    from cdm_cli.report.encode import sweep_csv_blocks
    from cdm_cli.report.serialize import sweep_columns

    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core, so the two threads share it
    gamma = (2.5, 2.0, 2.0, 2.0)
    q = np.random.default_rng(0).uniform(0.26, 0.95, points)
    sweep.sweep_mipd(TwoMassPlant.from_q(q[:1000]), gamma)  # first calls out of the timing

    def cpu(work) -> float:
        start = time.process_time()
        work()
        return (time.process_time() - start) / points * 1e6

    begin = time.perf_counter()
    result = sweep.sweep_mipd(TwoMassPlant.from_q(q), gamma)
    rate = points / (time.perf_counter() - begin)
    coefficients = characteristic_coefficients_rows(result.q_values, result.tau, gamma)
    numerator, denominator = loop_polynomial_rows(
        result.q_values, gains_from_coefficients(coefficients, result.q_values)
    )
    unit = StepResponse([1.0], coefficients_from_ratios(gamma, 1.0, 1.0))
    columns = sweep_columns(result)
    parts = {
        "sweep_mipd (all below but the peak and the text)": lambda: sweep.sweep_mipd(TwoMassPlant.from_q(q), gamma),
        "  margins (PM, GM, Ms, Mt, stability)": lambda: loop_margins_rows(numerator, denominator, with_poles=False),
        "  drive response family": lambda: family_step_metrics(unit, 1.0 / result.tau**2),
        "load-step peak": lambda: sweep.load_step_peaks(result),
        "CSV text": lambda: "".join(sweep_csv_blocks([columns])),
    }
    print(f"CPU time per point, {points} random q, one thread on one core:")
    for name, work in parts.items():
        print(f"  {name:50s} {cpu(work):6.1f} us")
    print(f"sweep_mipd on one core: {rate:,.0f} points per second")


def million(base: list[str], runs: int) -> None:
    """10^6 points to CSV beside `cdm design`, interleaved; the peak RSS of the sweep."""
    spec = str(ROOT / "specs" / "benchmark-drive.yaml")
    design, sweep, peak = [], [], 0
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(runs):
            begin = time.perf_counter()
            subprocess.run(base + ["design", spec, "-f", "json"], check=False, stdout=subprocess.DEVNULL, cwd=ROOT)
            design.append(time.perf_counter() - begin)
            begin = time.perf_counter()
            child = subprocess.Popen(
                base
                + [
                    "sweep-q",
                    "--q-min",
                    "0.25",
                    "--q-max",
                    "0.95",
                    "--points",
                    "1000000",
                    "--format",
                    "csv",
                    "-o",
                    str(Path(folder) / "million.csv"),
                ],
                cwd=ROOT,
            )
            _, _, usage = os.wait4(child.pid, 0)
            sweep.append(time.perf_counter() - begin)
            peak = max(peak, usage.ru_maxrss)
    ratio = statistics.median(sweep) / statistics.median(design)
    print(
        f"10^6 points to CSV: median {statistics.median(sweep):.1f} s, cdm design {statistics.median(design):.3f} s "
        f"({runs} interleaved runs): {ratio:.0f}x cdm design; peak RSS {peak / 1024:.0f} MiB"
    )


if __name__ == "__main__":
    main()
