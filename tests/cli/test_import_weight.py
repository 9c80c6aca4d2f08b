"""Commands import only what they need: `cdm design`, also with --sample-time, never loads
scipy.signal or python-control (each alone costs about a second on the development machine;
README, Speed)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPEC = str(ROOT / "specs" / "benchmark-drive.yaml")
PROBE = """
import sys
from cdm_cli.cli import app
try:
    app(sys.argv[1:])
except SystemExit:
    pass
sys.stderr.write(repr(sorted(m for m in ('scipy.signal', 'control', 'matplotlib') if m in sys.modules)))
"""


@pytest.mark.parametrize("extra", [[], ["--sample-time", "0.001"], ["--sample-time", "0.001", "--method", "zoh"]])
def test_design_loads_neither_scipy_signal_nor_control(extra):
    result = subprocess.run(
        [sys.executable, "-c", PROBE, "design", SPEC, "-f", "json", *extra], cwd=ROOT, capture_output=True, text=True
    )
    assert '"gains"' in result.stdout
    assert result.stderr.strip().endswith("[]"), result.stderr
