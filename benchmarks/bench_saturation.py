"""The exact saturated simulation beside the previous one, and the memory of `cdm simulate`.

1. Speed: core.drive.simulate.simulate (switching instants located on the exact trajectory)
   against the previous algorithm (saturation decided once per step), taken from git
   (commit 8b1fe33, cdm_cli/core/simulate.py) and run in this process, at the default step
   on specs/measured-drive.yaml (normalized units, as run_scenario runs it), interleaved
   run by run, for the m-IPD and the PI with clamping, no anti-windup and back-calculation
   (which the previous one did not have: against its clamping run); prints the medians
   and their ratios (target <= 1.5x).
2. Memory: `cdm simulate ... -f json -o FILE` in a child process at a given number of
   samples, its peak resident set (resource.getrusage of the child), and MiB per sample.

    python benchmarks/bench_saturation.py [--runs 7] [--samples 1000000] [--skip-memory]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "measured-drive.yaml"
PREVIOUS = "8b1fe33"  # the last commit with the per-step saturation


def _previous_module():
    source = subprocess.run(
        ["git", "show", f"{PREVIOUS}:cdm_cli/core/simulate.py"], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout
    for old, new in (
        (".drive import", ".as_built import"),
        (".linalg import", "..numerics.linalg import"),
        (".realloop import", ".as_built_loop import"),
        ("from ..errors", "from ...errors"),
    ):
        source = source.replace(f"from {old}", f"from {new}") if old.startswith(".") else source.replace(old, new)
    spec = importlib.util.spec_from_loader("cdm_cli.core.drive._previous_simulate", loader=None)
    module = importlib.util.module_from_spec(spec)
    module.__package__ = "cdm_cli.core.drive"
    sys.modules[spec.name] = module  # dataclasses look their module up
    exec(compile(source, "previous simulate.py", "exec"), module.__dict__)
    return module


def speed(runs: int) -> None:
    sys.path.insert(0, str(ROOT))
    from cdm_cli.api._shared import design_of
    from cdm_cli.core.drive import simulate as current
    from cdm_cli.core.drive.as_built_loop import SpeedController
    from cdm_cli.core.drive.as_built_response import normalize
    from cdm_cli.spec import load_design_spec

    previous = _previous_module()
    spec = load_design_spec(SPEC)
    design, _ = design_of(spec)
    cases = {"m-IPD": SpeedController.from_gains(design.physical_gains)}
    from cdm_cli.core.drive.baseline import pi_controller

    cases["PI (alpha 50)"] = pi_controller(spec.to_drive(), 50.0)
    title = "run (1 s, reference 100 rad/s, limit 5 N m, load 0.5 N m)"
    print(f"{title:<58} {'previous ms':>11} {'exact ms':>9} {'ratio':>6}")
    worst = 0.0
    # (label, the previous module's anti_windup, the exact one's): the previous had no back-calculation,
    # so that row is measured against its clamping run
    modes = (
        ("clamp", True, "clamp"),
        ("none", False, "none"),
        ("back-calculation (vs clamp)", True, "back-calculation"),
    )
    for label, ctrl in cases.items():
        plant, c, k = normalize(spec.to_drive(), ctrl)
        common = dict(reference=100.0, load_torque=0.5 / k.torque, load_at_s=0.5 * k.omega_a, torque_max=5.0 / k.torque)
        for name, old_mode, new_mode in modes:
            old = previous.Scenario(**common, anti_windup=old_mode)
            new = current.Scenario(**common, anti_windup=new_mode)
            times: dict[str, list[float]] = {"previous": [], "exact": []}
            for _ in range(runs):
                for which, module, scenario in (("previous", previous, old), ("exact", current, new)):
                    start = time.perf_counter()
                    module.simulate(plant, c, scenario, 1.0 * k.omega_a)
                    times[which].append(time.perf_counter() - start)
            a, b = statistics.median(times["previous"]), statistics.median(times["exact"])
            worst = max(worst, b / a)
            print(f"{label + ', ' + name:<58} {1e3 * a:>11.1f} {1e3 * b:>9.1f} {b / a:>5.2f}x")
    print(f"exact / previous, worst case: {worst:.2f}x (target <= 1.5x)")


def memory(samples: int, baseline: bool) -> None:
    """Peak RSS of one `cdm simulate` in a child process writing JSON to a file."""
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "sim.json"
        step = 1e-5
        command = [
            sys.executable,
            "-m",
            "cdm_cli",
            "simulate",
            str(SPEC),
            "--reference",
            "100",
            "--step",
            str(step),
            "--duration",
            repr(step * (samples - 1)),
            "-f",
            "json",
            "-o",
            str(out),
        ]
        if baseline:
            command += ["--baseline", "pi"]
        before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        start = time.perf_counter()
        done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, env=dict(os.environ))
        elapsed = time.perf_counter() - start
        peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # KiB on Linux: the largest child so far
        size = out.stat().st_size if out.exists() else 0
    label = f"cdm simulate -f json, {samples:,} samples" + (" --baseline pi" if baseline else "")
    note = "" if peak > before else " (an earlier child was larger)"
    print(
        f"{label:<52} exit {done.returncode}, {elapsed:6.1f} s, peak RSS {peak / 1024:7.1f} MiB{note}, "
        f"{peak * 1024 / samples:6.0f} B/sample, file {size / 2**20:6.1f} MiB"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument(
        "--samples", type=int, action="append", help="trace lengths for the memory runs (default 100,000 and 1,000,000)"
    )
    parser.add_argument("--skip-memory", action="store_true")
    args = parser.parse_args()
    speed(args.runs)
    if not args.skip_memory:
        for samples in sorted(args.samples or [100_000, 1_000_000]):
            memory(samples, baseline=True)


if __name__ == "__main__":
    main()
