"""Nominal m-IPD design beside the tuned one (gamma_4 free), for q = 0.5 and q = 0.8.

Runs `cdm tune` on the normalized plant for both objectives with gamma_4 free,
and for the phase margin with gamma_3 free too, the load and drive overshoot
limited to 2 %, and prints phase margin, Ms, overshoot and rise time of each
design, as quoted in the README.

    python benchmarks/tune_examples.py
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from typer.testing import CliRunner

from cdm_cli.cli import app


def main() -> None:
    runner = CliRunner()
    header = f"{'q':>4} {'design':<31} {'tau':>6} {'gamma3':>7} {'gamma4':>7} {'PM deg':>7} {'Ms':>6} {'OS load %':>9} {'OS drive %':>10} {'rise load':>9}"
    print(header)
    with tempfile.TemporaryDirectory() as folder:
        for q in (0.5, 0.8):
            spec = Path(folder) / f"q{q}.yaml"
            spec.write_text(f"plant:\n  q: {q}\n")
            for objective, free in (("phase-margin", "gamma4"), ("ms", "gamma4"), ("phase-margin", "gamma3,gamma4")):
                result = runner.invoke(
                    app,
                    ["tune", str(spec), "--objective", objective, "--overshoot-max", "2", "--free", free, "-f", "json"],
                )
                data = json.loads(result.stdout)
                rows = (
                    [("nominal", data["comparison"]["nominal"])]
                    if objective == "phase-margin" and free == "gamma4"
                    else []
                )
                label = f"tuned, {objective}" + (", g3 free" if "gamma3" in free else "")
                rows.append((label, data["comparison"]["tuned"]))
                for label, d in rows:
                    r, load, drive = d["robustness"], d["response"]["load"], d["response"]["drive"]
                    print(
                        f"{q:>4} {label:<31} {d['tau']['value']:>6.3f} {d['gamma'][2]:>7.4f} {d['gamma'][3]:>7.4f} {r['phase_margin_deg']:>7.2f} "
                        f"{r['ms']:>6.3f} {load['overshoot_pct']:>9.3f} {drive['overshoot_pct']:>10.3f} {load['rise_time_s']:>9.3f}"
                    )


if __name__ == "__main__":
    main()
