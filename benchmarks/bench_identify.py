"""`cdm identify` on a 1,000-point measurement beside `cdm design`, in one run, and their ratio.

Both run as whole commands in fresh processes (start-up included), interleaved so
that the machine's load falls on both alike; the median of each is compared
(target: identify at most 3x design). Then the core alone: reading the CSV and
the fit, in-process.

    python benchmarks/bench_identify.py [--runs 11]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cdm_cli.core.drive.as_built import DrivePlant  # noqa: E402
from cdm_cli.core.drive.identify import fit_drive  # noqa: E402
from cdm_cli.io.frf import read_frf  # noqa: E402

SPEC = ROOT / "specs" / "benchmark-drive.yaml"
# The two-inertia drive of test_identify.py with a 0.5 ms torque lag and a 0.2 ms delay.
PLANT = DrivePlant(Jm=4.016e-3, Jl=2.921e-3, Ks=39.21, cs=0.05, torque_lag_s=5e-4, delay_s=2e-4)


def write_measurement(path: Path, points: int = 1000) -> None:
    rng = np.random.default_rng(0)
    hz = np.geomspace(1.0, 1000.0, points)
    response = PLANT.frequency_response(2 * np.pi * hz)
    response *= np.exp(0.02 * (rng.standard_normal(points) + 1j * rng.standard_normal(points)))
    with open(path, "w") as stream:
        stream.write("frequency_hz,magnitude_db,phase_deg\n")
        for f, g in zip(hz, response):
            stream.write(f"{f:.8g},{20 * np.log10(abs(g)):.6f},{np.degrees(np.angle(g)):.4f}\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=11)
    runs = parser.parse_args().runs
    cdm = shutil.which("cdm")
    # The checkout's package, not whichever `cdm` is installed.
    base = [sys.executable, "-m", "cdm_cli"]
    with tempfile.TemporaryDirectory() as folder:
        frf = Path(folder) / "drive-frf.csv"
        write_measurement(frf)
        cases = {
            "cdm design (json)": base + ["design", str(SPEC), "-f", "json"],
            "cdm identify, 1000 points, --with-lag --with-delay (json)": base
            + ["identify", str(frf), "--with-lag", "--with-delay", "-f", "json"],
            "cdm identify, same, -o spec.yaml": base
            + ["identify", str(frf), "--with-lag", "--with-delay", "-o", str(Path(folder) / "spec.yaml")],
        }
        times: dict[str, list[float]] = {name: [] for name in cases}
        for _ in range(runs):
            for name, command in cases.items():
                start = time.perf_counter()
                done = subprocess.run(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
                times[name].append(time.perf_counter() - start)
                if done.returncode != 0:
                    raise SystemExit(f"{name} failed ({done.returncode}): {done.stderr.decode()}")
        print(f"whole commands, {runs} interleaved runs each ({'cdm on PATH ignored' if cdm else 'python -m cdm_cli'})")
        print(f"{'command':60s} {'median':>8s} {'fastest':>8s}")
        for name, values in times.items():
            print(f"{name:60s} {statistics.median(values):7.3f}s {min(values):7.3f}s")
        design = statistics.median(times["cdm design (json)"])
        for name in list(cases)[1:]:
            print(f"ratio {name} / design: {statistics.median(times[name]) / design:.2f}x (target <= 3x)")

        start = time.perf_counter()
        for _ in range(20):
            measured = read_frf(frf)
        read = (time.perf_counter() - start) / 20
        fit_drive(measured.omega, measured.response, True, True)  # imports scipy.optimize once
        start = time.perf_counter()
        for _ in range(20):
            fit = fit_drive(measured.omega, measured.response, True, True)
        fitting = (time.perf_counter() - start) / 20
        print(
            f"core: read_frf {1e3 * read:.1f} ms, fit_drive {1e3 * fitting:.1f} ms "
            f"({fit.evaluations} model evaluations, rms {fit.rms_error_db:.3f} dB, {fit.rms_error_deg:.2f} deg)"
        )


if __name__ == "__main__":
    main()
