"""`cdm reproduce`: the figures exist, and numbers.json agrees with the papers except where they are wrong.

Reference values and where they come from:
- paper 000, eq. (8): the exact 10-90 % rise time of the nominal 5th order at tau = 1 is 1.1160
  (shared/papers/README: the paper's 1.0962 is not what a precise computation gives);
- (29)-(31): with the nominal ratios the denominator of (29) is -(x^2 - 50 x + 125)/125 in
  x = tau^2, so tau_min, tau_max = sqrt(25 -+ 10 sqrt 5) = 1.62460, 6.88191;
- (32) with the nominal ratios: x^2 - 200 q x + 2500 q = 0, so at q = 0.6 tau2 = sqrt(60 - sqrt 2100),
  and at q = 1/4 the double root tau = 5;
- the 2nd order with gamma_1 = 2.5: zeta = 1/(2 sqrt 0.4), overshoot exp(-pi zeta/sqrt(1 - zeta^2));
- paper 001, section 2.4: P = 0.25 s^5 + s^4 + 2 s^3 + 2 s^2 + s + 0.2, k2, k1, k0 = 0.5, 1, 0.2, tau = 5;
- Theorem 5 (ii), n = 8: alpha_3 = 2.2 (sin(3pi/8) + sin(pi/8))/(2 sin(3pi/8)) = 1.1 (1 + tan(pi/8)) = 1.1 sqrt 2;
- the 8th-order example: a_8 = tau^8 / (alpha_7 alpha_6^2 ... alpha_1^7) (eq. 7) with the printed ratios,
  about 0.000601; overshoot about 0.23 % and 2 % settling time about 4.7 s (shared/papers/README).
"""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.reproduction import papers as rp

runner = CliRunner()
PNG = b"\x89PNG\r\n\x1a\n"
FIGURES = {
    "paper000": [f"fig{n:02d}.png" for n in (1, 2, 3, 4, 6, 8, 9, 11, 12, 13, 14)],
    "paper001": ["fig02.png", "fig04.png", "fig05.png"],
}
# The paper's own errors, as (source prefix, words of the quantity): these must disagree.
KNOWN = {
    "paper000": [
        ("eq. (8)", "rise time"),
        ("eq. (13)", "leading coefficient"),
        ("eq. (17)", "Kd"),
        ("eq. (31)", "tau_min"),
        ("section 3.3", "phase margin"),
    ],
    "paper001": [
        ("section 2.4", "highest index"),
        ("section 3.2, Theorem 5", "alpha_3,"),
        ("section 3.2, Theorem 5", "alpha_5,"),
        ("section 3.2, example", "a_8 "),
        ("section 3.2, example", "a_5 "),
    ],
}


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """Both reproductions, run once through the command line: {paper: (result, folder, numbers.json)}."""
    out = {}
    for paper in ("paper000", "paper001"):
        folder = tmp_path_factory.mktemp(paper) / "out"  # missing: the command creates it
        result = runner.invoke(app, ["reproduce", paper, "-o", str(folder)])
        data = json.loads((folder / "numbers.json").read_text()) if (folder / "numbers.json").exists() else None
        out[paper] = (result, folder, data)
    return out


def _entry(data, source: str, words: str) -> dict:
    found = [e for e in data["entries"] if e["source"].startswith(source) and words in e["quantity"]]
    assert len(found) == 1, (source, words, [e["quantity"] for e in found])
    return found[0]


@pytest.mark.parametrize("paper", ["paper000", "paper001"])
def test_every_figure_is_a_png_and_nothing_else_is_left(reproduced, paper):
    result, folder, data = reproduced[paper]
    assert result.exit_code == 0, result.output
    for name in FIGURES[paper]:
        assert (folder / name).read_bytes()[:8] == PNG, name
    assert sorted(p.name for p in folder.iterdir()) == sorted(FIGURES[paper] + ["numbers.json"])  # no temporaries
    assert [f["file"] for f in data["figures"]] == FIGURES[paper]
    assert "fig05.png" not in FIGURES["paper000"] and {s["figure"] for s in data["skipped"]} >= (
        {"Fig. 5", "Fig. 7", "Fig. 10"} if paper == "paper000" else {"Fig. 1"}
    )


@pytest.mark.parametrize("paper", ["paper000", "paper001"])
def test_entries_agree_except_the_papers_known_errors(reproduced, paper):
    _, _, data = reproduced[paper]
    known = [_entry(data, source, words) for source, words in KNOWN[paper]]
    for entry in known:
        assert entry["agrees"] is False and entry["known_discrepancy"] is True and entry["note"], entry
    others = [e for e in data["entries"] if e not in known]
    assert others and all(e["agrees"] for e in others), [e for e in others if not e["agrees"]]
    assert not any(e["known_discrepancy"] for e in others)
    assert data["counts"]["unexpected"] == 0
    for entry in data["entries"]:
        assert set(entry) >= {"source", "quantity", "printed", "computed", "agrees", "note"}


def test_paper000_values_against_closed_forms(reproduced):
    _, _, data = reproduced["paper000"]
    rise = _entry(data, "eq. (8)", "rise time")
    assert rise["printed"] == 1.0962 and rise["computed"] == pytest.approx(1.1160, abs=5e-5)
    assert _entry(data, "eq. (30)", "tau_max")["computed"] == pytest.approx(
        math.sqrt(25 + 10 * math.sqrt(5)), rel=1e-12
    )
    tau_min = _entry(data, "eq. (31)", "tau_min")
    assert tau_min["computed"] == pytest.approx(math.sqrt(25 - 10 * math.sqrt(5)), rel=1e-12)
    assert "2.2975" in tau_min["note"]  # the printed form, gamma_3 outside the root: 5 sqrt((1 - sqrt 0.8)/2) 2
    assert 5 * math.sqrt((1 - math.sqrt(0.8)) / 2) * 2 == pytest.approx(2.29753, abs=1e-5)
    tau2, tau1 = _entry(data, "eq. (32)", "q = 0.6")["computed"]
    assert tau2 == pytest.approx(math.sqrt(60 - math.sqrt(2100)), rel=1e-12)
    assert tau1 == pytest.approx(math.sqrt(60 + math.sqrt(2100)), rel=1e-12)
    assert _entry(data, "eq. (34)", "smallest q")["computed"] == 0.25
    zeta = 1 / (2 * math.sqrt(0.4))
    overshoot = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert _entry(data, "Fig. 3", "order 2,")["computed"] == pytest.approx(overshoot, rel=1e-9)
    assert _entry(data, "Fig. 2", "order 4 ")["computed"] == pytest.approx(2.5892, abs=1e-4)  # README of the tool
    kd = _entry(data, "eq. (17)", "Kd")
    assert kd["printed"] == "Kd_star * Jm / a" and "cannot be evaluated" in kd["note"]


def test_paper000_phase_margin_at_q_085_by_a_dense_grid(reproduced):
    """Independent of core.numerics.margins: |L| = 1 located by bisection on L(jw) of (35) itself."""
    from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd, loop_polynomials

    design = design_mipd(TwoMassPlant.from_q(0.85))
    num, den = loop_polynomials(0.85, design.gains)

    def loop(w):
        return np.polyval(num, 1j * w) / np.polyval(den, 1j * w)

    w = np.geomspace(1e-3, 1e3, 200_001)
    excess = np.abs(loop(w)) - 1
    margins = []
    for k in np.nonzero(np.sign(excess[:-1]) != np.sign(excess[1:]))[0]:
        lo, hi = w[k], w[k + 1]
        if abs(excess[k]) > 1 or abs(excess[k + 1]) > 1:  # a pole or zero on the jw axis, not a crossing
            continue
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.sign(abs(loop(mid)) - 1) == np.sign(excess[k]) else (lo, mid)
        margins.append((np.degrees(np.angle(loop(lo))) + 360) % 360 - 180)
    pm = min(margins, key=abs)
    entry = _entry(reproduced["paper000"][2], "section 3.3", "phase margin")
    assert entry["computed"] == pytest.approx(pm, abs=1e-6)
    assert 5.0 < pm < 5.5 and entry["agrees"] is False


def test_paper001_values_against_the_paper(reproduced):
    _, _, data = reproduced["paper001"]
    printed = [0.25, 1, 2, 2, 1, 0.2]
    assert [_entry(data, "section 2.4", f"a_{5 - k} of P")["computed"] for k in range(6)] == printed
    for name, value in (("k2", 0.5), ("k1", 1.0), ("k0", 0.2)):
        assert _entry(data, "section 2.4, eq. (9)", f"{name} solved")["computed"] == pytest.approx(value, rel=1e-12)
    assert _entry(data, "section 2.4, eq. (9)", "tau solved")["computed"] == pytest.approx(5.0, rel=1e-12)
    stars = [_entry(data, "section 2.4, eq. (4)", f"alpha_{i}*")["computed"] for i in (4, 3, 2, 1)]
    assert stars == pytest.approx([0.5, 1.0, 0.9, 0.5], rel=1e-12)
    assert _entry(data, "section 3.2, Theorem 5", "alpha_3,")["computed"] == pytest.approx(
        1.1 * math.sqrt(2), rel=1e-12
    )
    alpha = [2.2, 1.695, 1.555, 1.521, 1.555, 1.695, 2.2]
    a8 = 2.83**8 / math.prod(alpha[7 - j] ** j for j in range(1, 8))  # alpha_7^1 alpha_6^2 ... alpha_1^7
    entry = _entry(data, "section 3.2, example", "a_8 ")
    assert entry["printed"] == 0.006 and entry["computed"] == pytest.approx(a8, rel=1e-12)
    assert entry["computed"] == pytest.approx(0.000601, abs=5e-7) and "unstable" in entry["note"]
    assert _entry(data, "section 3.2, example", "overshoot")["computed"] == pytest.approx(0.23, abs=0.01)
    assert _entry(data, "section 3.2, example", "settling")["computed"] == pytest.approx(4.74, abs=0.01)


def test_agreement_follows_the_printed_digits():
    assert rp.rounded("s", "q", "1.0962", 1.09624).agrees and not rp.rounded("s", "q", "1.0962", 1.09626).agrees
    assert rp.rounded("s", "q", "0.5", 0.54).agrees and not rp.rounded("s", "q", "0.50", 0.506).agrees
    assert rp.approximate("s", "q", "2.5", 2.59).agrees and not rp.approximate("s", "q", "2.5", 2.61).agrees
    assert rp.approximate("s", "q", "5", 4.1).agrees and not rp.approximate("s", "q", "5", 3.9).agrees
    assert rp.formula("s", "q", "2 * x", {"x": 1.5}, 3.0).agrees
    assert not rp.formula("s", "q", "2 * a", {"x": 1.5}, 3.0).agrees  # an undefined symbol never agrees


def test_a_correct_entry_that_disagrees_exits_1(monkeypatch, tmp_path):
    monkeypatch.setattr(rp.Paper001, "PRINTED_ALPHA", ("2", "2", "2.1", "2.5"))
    result = runner.invoke(app, ["reproduce", "paper001", "-o", str(tmp_path)])
    assert result.exit_code == 1
    assert "unexpected: section 2.4, eq. (2): alpha_2" in result.stderr
    data = json.loads((tmp_path / "numbers.json").read_text())
    assert data["counts"]["unexpected"] == 1


def test_bad_output_folders_exit_2_before_any_work(tmp_path):
    file = tmp_path / "file"
    file.write_text("x")
    for target, words in ((file, "not a folder"), (tmp_path / "missing" / "out", "does not exist")):
        result = runner.invoke(app, ["reproduce", "paper001", "-o", str(target)])
        assert result.exit_code == 2 and words in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
    result = runner.invoke(app, ["reproduce", "paper002", "-o", str(tmp_path)])
    assert result.exit_code == 2


def test_help_has_an_example():
    result = runner.invoke(app, ["reproduce", "--help"])
    assert result.exit_code == 0 and "cdm reproduce paper000 -o" in result.stdout


def test_sigterm_leaves_no_temporary_file(tmp_path, root):
    """Stopped part-way, the command leaves only whole files (no temporaries) and exits 128 + SIGTERM."""
    import os
    import signal
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(root)}
    process = subprocess.Popen(
        [sys.executable, "-m", "cdm_cli", "reproduce", "paper000", "-o", str(tmp_path)],
        cwd=root,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    for line in process.stderr:
        if "fig03.png" in line:
            process.send_signal(signal.SIGTERM)
            break
    process.communicate(timeout=60)
    assert process.returncode == 128 + signal.SIGTERM
    names = [p.name for p in tmp_path.iterdir()]
    assert "fig01.png" in names and not [n for n in names if n.startswith(".")] and "numbers.json" not in names
