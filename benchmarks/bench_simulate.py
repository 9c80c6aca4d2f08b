"""`cdm simulate` (a 1 s trace at 10 kHz) beside `cdm design` on the same spec, in one run.

Both are whole commands in fresh processes (start-up included), interleaved run by
run so that machine noise hits them alike; prints the medians and their ratio
(the target is at most 2x). Also times the simulation core alone.

    python benchmarks/bench_simulate.py [--runs 9]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "measured-drive.yaml"


def _once(command: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - start


def _core(runs: int) -> float:
    sys.path.insert(0, str(ROOT))
    from cdm_cli.api._shared import design_of
    from cdm_cli.core.drive.as_built_loop import SpeedController
    from cdm_cli.core.drive.as_built_response import run_scenario
    from cdm_cli.core.drive.simulate import Scenario
    from cdm_cli.spec import load_design_spec

    spec = load_design_spec(SPEC)
    design, _ = design_of(spec)
    controller = SpeedController.from_gains(design.physical_gains)
    scenario = Scenario(reference=100.0, load_torque=0.5, load_at_s=0.5, torque_max=5.0)
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        run_scenario(spec.to_drive(), controller, scenario, 1.0, 1e-4)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=9)
    runs = parser.parse_args().runs
    base = [sys.executable, "-m", "cdm_cli"]
    cases = {
        "cdm design (json)": base + ["design", str(SPEC), "-f", "json"],
        "cdm simulate 1 s @ 10 kHz": base
        + ["simulate", str(SPEC), "--reference", "100", "--duration", "1", "--step", "1e-4", "-f", "json"],
        "cdm simulate ... --baseline pi": base
        + [
            "simulate",
            str(SPEC),
            "--reference",
            "100",
            "--duration",
            "1",
            "--step",
            "1e-4",
            "--baseline",
            "pi",
            "-f",
            "json",
        ],
    }
    results: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(runs):
        for name, command in cases.items():
            results[name].append(_once(command))
    print(f"{'command':<34} {'median s':>9} {'fastest s':>10}   ({runs} runs each)")
    for name, times in results.items():
        print(f"{name:<34} {statistics.median(times):>9.3f} {min(times):>10.3f}")
    design = statistics.median(results["cdm design (json)"])
    simulate = statistics.median(results["cdm simulate 1 s @ 10 kHz"])
    print(f"cdm simulate / cdm design: {simulate / design:.2f}x (target <= 2x)")
    print(f"core: run_scenario, 10 001 samples with torque limit and load step: {1e3 * _core(runs):.1f} ms")


if __name__ == "__main__":
    main()
