"""`cdm identify`: the fit recovers known drives within its stated errors, refuses what the data
cannot tell, reads every accepted CSV form, rejects bad files with line and column, and writes a
spec that designs the controller of the true plant.

Reference: the measurements are synthesized from DrivePlant.frequency_response (checked against
a state-space model in test_drive.py) for the CDM literature's two-inertia drive, with complex
log-normal noise G (1 + e), e = sigma (n1 + j n2): for it the Gauss-Newton covariance the fit
reports is the exact large-sample covariance, so the normalized errors (estimate - truth)/sigma
should scatter like a standard normal.
"""

import csv
import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from cdm_cli.api._shared import design_of
from cdm_cli.cli import app
from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.identify import MAX_RELATIVE_SIGMA, UndeterminedParameter, features, fit_drive
from cdm_cli.errors import SpecError
from cdm_cli.io.frf import MAX_BYTES, read_frf

DATA = Path(__file__).resolve().parents[2] / "data"
runner = CliRunner()

# The two-inertia drive of cdmtb's sample (as in test_drive.py), with shaft damping: f_a 18.4 Hz, f_r 24.2 Hz.
TRUE = {"Jm": 4.016e-3, "Jl": 2.921e-3, "Ks": 39.21, "cs": 0.05}
LAG, DELAY = 5e-4, 2e-4


def true_values(lag=0.0, delay=0.0) -> dict:
    values = dict(TRUE, torque_lag_s=lag, delay_s=delay)
    J = values["Jm"] + values["Jl"]
    values.update(
        omega_a=math.sqrt(values["Ks"] / values["Jl"]),
        omega_r=math.sqrt(values["Ks"] * J / (values["Jm"] * values["Jl"])),
        q=values["Jm"] / J,
    )
    return values


def measurement(points=1000, noise=0.02, seed=0, lag=0.0, delay=0.0, f_min=1.0, f_max=500.0, scale=1.0, **plant):
    """Frequencies (rad/s) and the noisy complex response of the true drive (torque unit scaled by `scale`)."""
    rng = np.random.default_rng(seed)
    omega = 2 * np.pi * np.geomspace(f_min, f_max, points)
    values = dict(TRUE, **plant)
    exact = DrivePlant(**values, torque_lag_s=lag, delay_s=delay).frequency_response(omega) / scale
    return omega, exact * np.exp(noise * (rng.standard_normal(points) + 1j * rng.standard_normal(points)))


def write_csv(path: Path, omega, response, wrap=True, seed=0) -> Path:
    """frequency_hz, magnitude_db, phase_deg as a drive exports them: phase wrapped to +-180 deg,
    and on a random third of the rows shifted by a whole turn as some exporters do."""
    phase = np.degrees(np.angle(response))
    if wrap:
        phase += 360.0 * np.random.default_rng(seed + 100).integers(-1, 2, len(phase))
    else:
        phase = np.degrees(np.unwrap(np.angle(response)))
    with open(path, "w") as stream:
        stream.write("frequency_hz,magnitude_db,phase_deg\n")
        for w, m, p in zip(omega / (2 * np.pi), 20 * np.log10(np.abs(response)), phase):
            stream.write(f"{w:.10g},{m:.10g},{p:.10g}\n")
    return path


def normalized_errors(fit, truth) -> dict:
    """(log estimate - log truth) / relative sigma: the error in units of the stated 1 sigma."""
    names = list(fit.fitted) + ["omega_a", "omega_r", "q"]
    return {n: math.log(fit.value(n) / truth[n]) / fit.relative_sigma[n] for n in names}


# -- the fit -----------------------------------------------------------------------------------
@pytest.mark.parametrize("lag", [0.0, LAG], ids=["no-lag", "lag"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_known_drive_within_stated_uncertainty(tmp_path, seed, lag):
    """Through the CSV with a wrapped phase: every parameter within 4 sigma, and sigma itself of the
    size the noise implies (2 % noise on 1000 points: well under 1 % on every parameter)."""
    omega, response = measurement(seed=seed, lag=lag)
    read = read_frf(write_csv(tmp_path / "frf.csv", omega, response, seed=seed))
    fit = fit_drive(read.omega, read.response, with_lag=lag > 0)
    assert fit.fitted == ("Jm", "Jl", "Ks", "cs") + (("torque_lag_s",) if lag else ())
    for name, z in normalized_errors(fit, true_values(lag)).items():
        assert abs(z) < 4, (name, z)
        assert 1e-5 < fit.relative_sigma[name] < 0.01, name
    # 2 % complex noise is 0.17 dB and 1.15 deg rms; the fit leaves just that.
    assert fit.rms_error_db == pytest.approx(20 / math.log(10) * 0.02, rel=0.1)
    assert fit.rms_error_deg == pytest.approx(math.degrees(0.02), rel=0.1)
    assert abs(fit.residual_correlation) < 0.15


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_lag_and_delay_together(seed):
    omega, response = measurement(points=600, noise=0.03, seed=seed, lag=LAG, delay=DELAY, f_max=1000.0)
    fit = fit_drive(omega, response, with_lag=True, with_delay=True)
    for name, z in normalized_errors(fit, true_values(LAG, DELAY)).items():
        assert abs(z) < 4, (name, z)
        assert fit.relative_sigma[name] < 0.02, name


def test_stated_sigma_matches_the_scatter_over_many_seeds():
    """Over 40 seeds the normalized errors have unit spread (a chi-square bound at 40 samples:
    0.75 to 1.3 holds with probability above 99 %): sigma is neither optimistic nor padded."""
    z = np.array(
        [
            list(
                normalized_errors(
                    fit_drive(*measurement(points=300, noise=0.03, seed=s, lag=LAG), with_lag=True), true_values(LAG)
                ).values()
            )
            for s in range(40)
        ]
    )
    spread = z.std(axis=0)
    assert np.all((0.75 < spread) & (spread < 1.3)), spread
    assert np.all(np.abs(z.mean(axis=0)) < 0.5)


def test_exact_data_are_recovered_exactly():
    omega, response = measurement(noise=0.0, lag=LAG, delay=DELAY)
    fit = fit_drive(omega, response, with_lag=True, with_delay=True)
    truth = true_values(LAG, DELAY)
    for name in fit.fitted:
        assert fit.value(name) == pytest.approx(truth[name], rel=1e-7), name


def test_torque_unit_scales_the_parameters_and_nothing_else():
    """G in rad/s per (k N m): every parameter scales by k and the relative errors stay the same."""
    omega, response = measurement(seed=4)
    base, scaled = fit_drive(omega, response), fit_drive(omega, response / 1000.0)
    for name in ("Jm", "Jl", "Ks", "cs"):
        assert scaled.value(name) == pytest.approx(1000.0 * base.value(name), rel=1e-6)
        assert scaled.relative_sigma[name] == pytest.approx(base.relative_sigma[name], rel=1e-4)
    assert scaled.omega_a == pytest.approx(base.omega_a, rel=1e-8)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_features_start_near_the_truth(seed):
    """Starting values only: the notch and peak of |G| w sit within 8 % of w_a and w_r (the damping,
    zeta about 0.08 and 0.1 here, and the lag push the extrema apart by a few %), the inertias within 25 %,
    damping and lag within a factor 2. The fit tests show that least squares converges from them."""
    omega, response = measurement(points=300, seed=seed, lag=LAG)
    start, truth = features(omega, response, with_lag=True), true_values(LAG)
    assert start.omega_a == pytest.approx(truth["omega_a"], rel=0.08)
    assert start.omega_r == pytest.approx(truth["omega_r"], rel=0.08)
    for name in ("Jm", "Jl", "Ks"):
        assert getattr(start, name) == pytest.approx(truth[name], rel=0.25), name
    for name in ("cs", "torque_lag_s"):
        assert 0.5 < getattr(start, name) / truth[name] < 2, name


def test_fixed_parameter_is_held_and_the_rest_fitted():
    omega, response = measurement(seed=5)
    fit = fit_drive(omega, response, fixed={"Jm": TRUE["Jm"]})
    assert fit.plant.Jm == TRUE["Jm"] and "Jm" not in fit.fitted and "Jm" not in fit.relative_sigma
    for name in ("Jl", "Ks", "cs"):
        assert abs(normalized_errors(fit, true_values())[name]) < 4
    # Knowing Jm narrows what depends on it.
    free = fit_drive(omega, response)
    assert fit.relative_sigma["Jl"] < free.relative_sigma["Jl"]


def test_band_without_the_notch_is_refused():
    """From 20 Hz the anti-resonance (18.4 Hz) is outside the band: Jl and Ks are unknown."""
    omega, response = measurement(points=400, f_min=20.0)
    with pytest.raises(UndeterminedParameter, match="no anti-resonance"):
        fit_drive(omega, response)


def test_band_without_the_peak_is_refused():
    omega, response = measurement(points=400, f_max=22.0)
    with pytest.raises(UndeterminedParameter, match="no resonance peak"):
        fit_drive(omega, response)


def test_lag_the_data_do_not_show_is_refused_not_printed():
    """A lag fitted to lag-free data vanishes into the noise: refused by name, with the way out."""
    omega, response = measurement(points=400, seed=2)
    with pytest.raises(UndeterminedParameter, match=r"torque_lag_s is not determined.*drop --with-lag"):
        fit_drive(omega, response, with_lag=True)


def test_undamped_shaft_is_refused_until_cs_is_fixed():
    omega, response = measurement(points=400, seed=3, cs=0.0)
    with pytest.raises(UndeterminedParameter, match=r"cs is not determined.*--fix cs="):
        fit_drive(omega, response)
    fit = fit_drive(omega, response, fixed={"cs": 0.0})
    for name in ("Jm", "Jl", "Ks"):
        assert abs(normalized_errors(fit, dict(true_values(), cs=0.0))[name]) < 4


def test_missing_lag_widens_the_errors_to_cover_the_bias():
    """Lagged data fitted without the lag: a biased fit whose residuals follow a pattern. The
    widened errors still cover the truth, so no number is stated better than it is known."""
    omega, response = measurement(seed=6, lag=LAG)
    fit = fit_drive(omega, response, fixed={"cs": TRUE["cs"]})
    assert fit.residual_correlation > 0.9 and fit.sigma_inflation > 5
    assert abs(math.log(fit.plant.Jm / TRUE["Jm"])) > 0.05  # the bias is real ...
    for name, z in normalized_errors(fit, true_values()).items():
        assert abs(z) < 4, (name, z)  # ... and covered


def test_every_relative_error_is_bounded_or_refused():
    """Whatever the fit returns states each fitted parameter to MAX_RELATIVE_SIGMA or better."""
    for seed in range(3):
        fit = fit_drive(*measurement(points=60, noise=0.1, seed=seed))
        assert all(fit.relative_sigma[n] <= MAX_RELATIVE_SIGMA for n in fit.fitted)


@pytest.mark.parametrize(
    "fixed, message",
    [({"J": 1.0}, "not a model parameter"), ({"Jm": -1.0}, "positive"), ({"cs": float("inf")}, "finite")],
)
def test_bad_fixed_values_are_spec_errors(fixed, message):
    with pytest.raises(SpecError, match=message):
        fit_drive(*measurement(points=100), fixed=fixed)


# -- reading the CSV ---------------------------------------------------------------------------
def test_every_accepted_form_reads_the_same_response(tmp_path):
    omega, response = measurement(points=50, seed=7)
    hz = omega / (2 * np.pi)
    forms = {
        "frequency_hz,magnitude_db,phase_deg": (hz, 20 * np.log10(np.abs(response)), np.degrees(np.angle(response))),
        "omega_rad_s,magnitude,phase_deg": (omega, np.abs(response), np.degrees(np.unwrap(np.angle(response))) - 720),
        "frequency_hz,real,imag": (hz, response.real, response.imag),
        "Imag ; Real ; FREQUENCY_HZ": (response.imag, response.real, hz),
    }
    for index, (header, columns) in enumerate(forms.items()):
        delimiter = ";" if ";" in header else ","
        text = "\ufeff# exported sweep\n" + header + "\n"
        text += "".join(delimiter.join(f"{c[i]:.15g}" for c in columns) + "\n" for i in range(len(omega)))
        path = tmp_path / f"form{index}.csv"
        path.write_text(text, encoding="utf-8")
        read = read_frf(path)
        np.testing.assert_allclose(read.omega, omega, rtol=1e-13)
        np.testing.assert_allclose(read.response, response, rtol=1e-12)


def test_quoted_fields_and_every_line_ending_read_as_plain_ones(tmp_path):
    """Quoted fields closed on their line are read as csv does, and CR, LF and CR LF all end a line;
    the values are those of an unquoted LF file, row for row (no slot left unfilled)."""
    omega, response = measurement(points=30, seed=5)
    rows = [
        (f"{w / (2 * np.pi):.15g}", f"{20 * np.log10(abs(g)):.15g}", f"{math.degrees(np.angle(g)):.15g}")
        for w, g in zip(omega, response)
    ]
    plain = tmp_path / "plain.csv"
    plain.write_text("frequency_hz,magnitude_db,phase_deg\n" + "".join(",".join(r) + "\n" for r in rows))
    expected = read_frf(plain)
    for ending in ("\r\n", "\r", "\n"):
        quoted = tmp_path / "quoted.csv"
        quoted.write_bytes(
            (
                'frequency_hz,"magnitude_db",phase_deg'
                + ending
                + "".join(f'"{a}","{b}",{c}{ending}' for a, b, c in rows)
            ).encode()
        )
        read = read_frf(quoted)
        np.testing.assert_array_equal(read.omega, expected.omega)
        np.testing.assert_array_equal(read.response, expected.response)


def test_an_open_quote_is_named_by_its_own_line_not_the_last(tmp_path):
    """Before, the quote opened on line 13 took line 14 into its field: 30 rows filled 29 slots of an
    np.empty array, and the frequency the checks saw last was whatever the memory held (6.9e-310)."""
    with pytest.raises(SpecError, match=r"open-quote-merges-two-lines.csv:13: the quote opened at character 17"):
        read_frf(DATA / "bad-frf" / "open-quote-merges-two-lines.csv")


def test_columns_option_maps_and_skips(tmp_path):
    omega, response = measurement(points=40, seed=8)
    path = tmp_path / "drive.csv"
    with open(path, "w") as stream:
        stream.write("Freq [Hz],Gain,Phase,Coherence\n")
        for w, g in zip(omega, response):
            stream.write(f"{w / (2 * np.pi):.15g},{20 * np.log10(abs(g)):.15g},{math.degrees(np.angle(g)):.15g},1\n")
    mapping = "Freq [Hz]=frequency_hz,Gain=magnitude_db,Phase=phase_deg,Coherence=skip"
    result = runner.invoke(app, ["identify", str(path), "--columns", mapping, "-f", "json"])
    assert result.exit_code == 0, result.output
    direct = fit_drive(omega, response)
    assert json.loads(result.stdout)["plant"]["Jl"] == pytest.approx(direct.plant.Jl, rel=1e-8)
    result = runner.invoke(app, ["identify", str(path), "--columns", "Gain=magnitude_db"])
    assert result.exit_code == 2 and "column 1 'Freq [Hz]': unknown column" in result.stderr
    result = runner.invoke(app, ["identify", str(path), "--columns", "Gian=magnitude_db"])
    assert result.exit_code == 2 and "--columns Gian: no such column" in result.stderr


# Every file of the corpus and what its message must say: the line, and the row and column.
BAD_FILES = {
    "a-directory": ["is a directory"],
    "binary.csv": ["binary file"],
    "both-frequency-columns.csv": [":1:", "frequency_hz and omega_rad_s, not both"],
    "duplicate-column.csv": [":1:", "column 4 'phase_deg'", "given twice"],
    "empty.csv": ["no header", "accepted columns: frequency_hz or omega_rad_s"],
    "header-only.csv": ["0 data rows", "at least 20"],
    "inf-after-comments.csv": [":10: row 7, column 3 'phase_deg'", "finite number, got 'inf'"],
    "inf-magnitude.csv": [":13: row 12, column 2 'magnitude_db'", "'inf'"],
    "missing-frequency.csv": [":1:", "missing column frequency_hz or omega_rad_s", "accepted columns"],
    "missing-phase.csv": [":2:", "missing column phase_deg", "accepted columns"],
    "nan-phase.csv": [":8: row 7, column 3 'phase_deg'", "'nan'"],
    "negative-frequency.csv": [":2: row 1, column 1 'frequency_hz'", "not positive"],
    "no-header.csv": [":1:", "must be a header", "accepted columns"],
    "open-quote-merges-two-lines.csv": [":13: the quote opened at character 17 is not closed on this line"],
    "field-over-the-csv-limit.csv": [":8: a field is longer than 131072 characters"],
    "line-separator-inside-a-row.csv": [":10: row 9, column 2 'magnitude_db'", "got '25.\\u20289492'"],
    "not-a-number.csv": [":5: row 4, column 2 'magnitude_db'", "expected a number, got 'n/a'"],
    "polar-and-rectangular.csv": [":1:", "or real and imag, not both"],
    "repeated-frequency.csv": [":17: row 16, column 1 'frequency_hz'", "not above the one before it", "line 16"],
    "short-row.csv": [":14: row 13", "2 fields, but the header has 3"],
    "too-few-points.csv": ["19 data rows", "at least 20"],
    "unknown-column.csv": [":1:", "column 4 'coherence': unknown column", "frequency_hz or omega_rad_s", "NAME=skip"],
    "underscore-number.csv": [":5: row 4, column 2 'magnitude_db'", "expected a number, got '15_6159'"],
    "unordered-frequency.csv": [":12: row 11, column 1 'frequency_hz'", "increasing frequency"],
    "zero-frequency.csv": [":2: row 1, column 1 'frequency_hz'", "not positive"],
    "zero-linear-magnitude.csv": [":6: row 5, column 2 'magnitude'", "not positive"],
    "zero-response.csv": [":10: row 9, column 2 'real'", "response is zero"],
}


def test_the_corpus_is_fully_listed():
    assert sorted(p.name for p in (DATA / "bad-frf").iterdir()) == sorted(BAD_FILES)


def _assert_refused(result, path, fragments, tmp_path):
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(f"cdm: error: {path}")
    for fragment in fragments:
        assert fragment in result.stderr, (fragment, result.stderr)
    assert "Traceback" not in result.output and result.stdout == ""
    assert list(tmp_path.iterdir()) == []  # neither the spec nor the picture, nor a temporary file


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_file_exits_2_with_line_and_column_and_writes_nothing(name, tmp_path):
    path = DATA / "bad-frf" / name
    result = runner.invoke(
        app, ["identify", str(path), "-o", str(tmp_path / "spec.yaml"), "--plot", str(tmp_path / "fit.png")]
    )
    _assert_refused(result, path, BAD_FILES[name], tmp_path)


def test_file_over_the_size_cap_and_special_files_are_refused(tmp_path):
    big = tmp_path / "big.csv"
    big.write_text("frequency_hz,magnitude_db,phase_deg\n" + "1,0,0\n" * (MAX_BYTES // 6))
    out = tmp_path / "out"
    out.mkdir()
    result = runner.invoke(app, ["identify", str(big), "-o", str(out / "spec.yaml")])
    _assert_refused(result, big, ["a CSV table may be at most 1048576 bytes (1 MiB)"], out)
    for path, fragment in ((Path("/dev/null"), "not a regular file"), (tmp_path / "none.csv", "no such file")):
        result = runner.invoke(app, ["identify", str(path), "-o", str(out / "spec.yaml")])
        _assert_refused(result, path, [fragment], out)


def test_stdin_is_read_and_capped(tmp_path):
    omega, response = measurement(points=200, seed=9)
    text = write_csv(tmp_path / "frf.csv", omega, response).read_text()
    result = runner.invoke(app, ["identify", "-", "-f", "json"], input=text)
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["source"] == "<stdin>"
    result = runner.invoke(app, ["identify", "-"], input="x" * (MAX_BYTES + 1))
    assert result.exit_code == 2 and "<stdin>: larger than 1048576 bytes (1 MiB)" in result.stderr


# -- the command -------------------------------------------------------------------------------
def test_json_report_carries_the_fit(tmp_path):
    omega, response = measurement(seed=1, lag=LAG)
    path = write_csv(tmp_path / "frf.csv", omega, response)
    result = runner.invoke(app, ["identify", str(path), "--with-lag", "-f", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    fit = fit_drive(*[getattr(read_frf(path), k) for k in ("omega", "response")], with_lag=True)
    assert set(data["plant"]) == {"Jm", "Jl", "Ks", "cs", "omega_a", "omega_r", "q"}
    for key, value in data["plant"].items():
        assert value == pytest.approx(fit.value(key), rel=1e-12)
    assert data["actuator"] == {"torque_lag_s": pytest.approx(fit.plant.torque_lag_s, rel=1e-12)}
    assert "sensor" not in data
    assert data["fit"]["points"] == 1000 and data["fit"]["describes_data"] is True
    assert set(data["uncertainty"]) == {"Jm", "Jl", "Ks", "cs", "torque_lag_s", "omega_a", "omega_r", "q"}
    csv_result = runner.invoke(app, ["identify", str(path), "--with-lag", "-f", "csv"])
    (row,) = csv.DictReader(io.StringIO(csv_result.stdout))
    assert float(row["plant.Ks"]) == pytest.approx(fit.plant.Ks, rel=1e-12)
    assert json.loads(row["model.fitted"]) == data["model"]["fitted"]  # a list is one cell, JSON-encoded
    table = runner.invoke(app, ["identify", str(path), "--with-lag"])
    assert table.exit_code == 0 and "torque_lag_s" in table.stdout and "rms error" in table.stdout


def test_undetermined_parameter_exits_3_and_writes_nothing(tmp_path):
    omega, response = measurement(points=300, f_min=20.0)
    path = write_csv(tmp_path / "frf.csv", omega, response)
    out = tmp_path / "out"
    out.mkdir()
    result = runner.invoke(app, ["identify", str(path), "-o", str(out / "spec.yaml"), "--plot", str(out / "f.png")])
    assert result.exit_code == 3 and "no anti-resonance" in result.stderr and result.stdout == ""
    assert list(out.iterdir()) == []


def test_spec_is_never_written_onto_the_measurement(tmp_path):
    omega, response = measurement(points=200)
    path = write_csv(tmp_path / "frf.csv", omega, response)
    before = path.read_bytes()
    result = runner.invoke(app, ["identify", str(path), "-o", str(path)])
    assert result.exit_code == 2 and f"it is the input {path}; refusing to overwrite it" in result.stderr
    assert path.read_bytes() == before


@pytest.mark.parametrize("option", ["Jm", "Jm=", "Jm=abc", "J=1", "Jm=-1", "Jm=1,Jm=2"])
def test_bad_fix_option_exits_2(option, tmp_path):
    path = write_csv(tmp_path / "frf.csv", *measurement(points=200))
    result = runner.invoke(app, ["identify", str(path), "--fix", option])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output


def test_plot_shows_measured_and_fitted(tmp_path):
    path = write_csv(tmp_path / "frf.csv", *measurement(points=200))
    for suffix, magic in ((".png", b"\x89PNG"), (".svg", b"<?xml")):
        picture = tmp_path / f"fit{suffix}"
        result = runner.invoke(app, ["identify", str(path), "--plot", str(picture)])
        assert result.exit_code == 0, result.output
        assert picture.read_bytes().startswith(magic)
    result = runner.invoke(app, ["identify", str(path), "--plot", str(tmp_path / "fit.pdf")])
    assert result.exit_code == 2


def test_poor_fit_exits_1_but_reports(tmp_path):
    """40 % complex noise (3.5 dB, 23 deg rms): on 1000 points the parameters are still
    determined, but the model is far from every point, so the command says so and exits 1."""
    path = write_csv(tmp_path / "frf.csv", *measurement(noise=0.4, seed=11))
    spec = tmp_path / "spec.yaml"
    result = runner.invoke(app, ["identify", str(path), "-f", "json", "-o", str(spec)])
    assert result.exit_code == 1, result.output
    data = json.loads(result.stdout)
    assert data["fit"]["describes_data"] is False and data["fit"]["rms_error_db"] > 3
    assert "misses the measurement" in result.stderr
    assert "# WARNING: the model does not describe the measurement" in spec.read_text()


# -- the written spec designs the true plant's controller ---------------------------------------
def _load_written_spec(path: Path):
    """The project's design-spec loader, on the spec exactly as written (damping, lag and delay included)."""
    from cdm_cli.spec import load_design_spec

    return load_design_spec(path)


def _gains(Jm, Jl, Ks):
    from cdm_cli.core.drive.twomass import NOMINAL_GAMMA, TwoMassPlant, design_mipd

    g = design_mipd(TwoMassPlant(Jm=Jm, Jl=Jl, Ks=Ks), list(NOMINAL_GAMMA)).physical_gains
    return np.array([g.Kp, g.Ki, g.Kd, g.Td])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_written_spec_designs_the_true_plants_controller(tmp_path, seed):
    """The gains (15)-(18) designed from the written spec equal those of the true plant within
    4 sigma, sigma propagated from the fit's covariance of log Jm, log Jl, log Ks through the design
    (central differences of the gains in the log parameters)."""
    omega, response = measurement(seed=seed, lag=LAG, delay=DELAY)
    path = write_csv(tmp_path / "drive-frf.csv", omega, response, seed=seed)
    spec = tmp_path / "drive.yaml"
    result = runner.invoke(app, ["identify", str(path), "--with-lag", "--with-delay", "-o", str(spec)])
    assert result.exit_code == 0, result.output
    text = spec.read_text()
    assert re.search(
        r"^# Identified by `cdm identify .*drive-frf.csv --with-lag --with-delay` on \d{4}-\d\d-\d\d", text, re.M
    )
    assert "# Fit: rms error" in text
    for key in ("  Jm:", "  Jl:", "  Ks:", "  cs:", "actuator:\n  torque_lag_s:", "sensor:\n  delay_s:"):
        assert key in text

    loaded = _load_written_spec(spec)
    design, _ = design_of(loaded)
    spec_gains = np.array([getattr(design.physical_gains, k) for k in ("Kp", "Ki", "Kd", "Td")])
    true_gains = _gains(TRUE["Jm"], TRUE["Jl"], TRUE["Ks"])

    read = read_frf(path)
    fit = fit_drive(read.omega, read.response, with_lag=True, with_delay=True)
    assert (loaded.plant.Jm, loaded.plant.Jl, loaded.plant.Ks) == pytest.approx(
        (fit.plant.Jm, fit.plant.Jl, fit.plant.Ks), rel=1e-6
    )
    index = [fit.fitted.index(n) for n in ("Jm", "Jl", "Ks")]
    covariance = fit.covariance[np.ix_(index, index)]
    base, step = np.log([fit.plant.Jm, fit.plant.Jl, fit.plant.Ks]), 1e-5
    jacobian = np.column_stack(
        [(_gains(*np.exp(base + step * e)) - _gains(*np.exp(base - step * e))) / (2 * step) for e in np.eye(3)]
    )
    sigma = np.sqrt(np.einsum("ij,jk,ik->i", jacobian, covariance, jacobian))
    assert np.all(np.abs(spec_gains - true_gains) < 4 * sigma), (spec_gains, true_gains, sigma)
    assert np.all(sigma < 0.01 * np.abs(true_gains))  # and the fit's accuracy is worth having


def test_written_spec_of_a_small_q_drive_names_the_ip_controller(tmp_path):
    """q = Jm/J below 0.25, the m-IPD bound (34) for the nominal ratios: the spec asks for IP."""
    omega, response = measurement(points=400, seed=3, Jm=1.0e-3, Jl=8.0e-3, Ks=80.0, cs=0.05)
    path = write_csv(tmp_path / "frf.csv", omega, response)
    spec = tmp_path / "drive.yaml"
    result = runner.invoke(app, ["identify", str(path), "-o", str(spec)])
    assert result.exit_code == 0, result.output
    loaded = _load_written_spec(spec)
    assert loaded.controller == "ip" and loaded.plant.to_plant().q == pytest.approx(1 / 9, rel=0.02)
    design_of(loaded)  # feasible as written


def test_identify_has_help_text():
    result = runner.invoke(app, ["identify", "--help"])
    assert result.exit_code == 0 and "--with-lag" in result.stdout and "1 MiB" in result.stdout


def test_spec_folder_is_checked_before_the_fit(tmp_path):
    path = write_csv(tmp_path / "frf.csv", *measurement(points=100))
    result = runner.invoke(app, ["identify", str(path), "-o", str(tmp_path / "no" / "spec.yaml")])
    assert result.exit_code == 2 and "does not exist" in result.stderr and result.stdout == ""


_CELLS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=6),
    st.sampled_from(["", "1e400", "-0", "0x10", "1,5"]),
)


@settings(max_examples=150, deadline=None)
@given(
    header=st.lists(
        st.sampled_from(
            ["frequency_hz", "omega_rad_s", "magnitude_db", "magnitude", "phase_deg", "real", "imag", "x", ""]
        ),
        min_size=0,
        max_size=5,
    ),
    cells=st.lists(st.lists(_CELLS, min_size=0, max_size=5), min_size=0, max_size=30),
    delimiter=st.sampled_from([",", ";", "\t"]),
)
def test_reader_raises_only_spec_errors(tmp_path_factory, header, cells, delimiter):
    """Whatever the table holds, read_frf returns checked arrays or raises SpecError."""
    path = tmp_path_factory.mktemp("frf") / "any.csv"
    path.write_text("\n".join([delimiter.join(header)] + [delimiter.join(row) for row in cells]) + "\n")
    try:
        read = read_frf(path)
    except SpecError as exc:
        assert str(exc)  # refused, with a message
    else:
        assert read.points >= 20 and np.all(np.diff(read.omega) > 0) and np.all(np.isfinite(read.response))


def test_fixed_values_from_the_command_line_reach_report_and_spec(tmp_path):
    path = write_csv(tmp_path / "frf.csv", *measurement(seed=12, lag=LAG))
    spec = tmp_path / "spec.yaml"
    result = runner.invoke(
        app,
        ["identify", str(path), "--fix", "Jm=4.016e-3", "--fix", "torque_lag_s=5e-4", "-f", "json", "-o", str(spec)],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["model"]["fixed"] == {"Jm": 4.016e-3, "torque_lag_s": 5e-4}
    assert data["model"]["fitted"] == ["Jl", "Ks", "cs"] and data["model"]["with_lag"] is True
    assert data["plant"]["Jm"] == 4.016e-3 and data["actuator"]["torque_lag_s"] == 5e-4
    assert "Jm" not in data["uncertainty"]
    text = spec.read_text()
    assert "--fix Jm=0.004016 --fix torque_lag_s=0.0005" in text
    assert re.search(r"^  Jm: 0\.004016 .*held by --fix$", text, re.M)
    assert re.search(r"^  torque_lag_s: 0\.0005 .*held by --fix$", text, re.M)


def test_inverted_response_is_a_bad_measurement(tmp_path):
    """Speed and torque of opposite sign conventions: G becomes -G, +90 deg at low frequency."""
    omega, response = measurement(points=200, seed=13)
    with pytest.raises(SpecError, match="looks inverted"):
        fit_drive(omega, -response)
    path = write_csv(tmp_path / "frf.csv", omega, -response)
    result = runner.invoke(app, ["identify", str(path)])
    assert result.exit_code == 2 and result.stderr.startswith(f"cdm: error: {path}: the phase below the notch")


def test_the_readme_sweep_gives_back_its_drive():
    """specs/drive-frf.csv (its header names the drive it was made from): as the README says,
    every fitted and derived value lies within 2 of its stated sigma."""
    read = read_frf(Path(__file__).resolve().parents[3] / "specs" / "drive-frf.csv")
    fit = fit_drive(read.omega, read.response, with_lag=True, with_delay=True)
    for name, z in normalized_errors(fit, true_values(LAG, DELAY)).items():
        assert abs(z) < 2, (name, z)


# -- a model that misses part of the drive --------------------------------------------------------------
def second_resonance(omega, response, f_zero=120.0, f_pole=128.0, zeta=0.02):
    """The drive with a second resonance on the motor side: an antiresonance-resonance pair at f_zero, f_pole Hz
    (unit gain at low frequency), which the two-mass model cannot follow."""
    s = 1j * omega
    wz, wp = 2 * np.pi * f_zero, 2 * np.pi * f_pole
    return response * (s**2 + 2 * zeta * wz * s + wz**2) / (s**2 + 2 * zeta * wp * s + wp**2) * wp**2 / wz**2


def test_a_local_misfit_under_a_small_rms_does_not_describe_the_data(tmp_path):
    """A second resonance near 130 Hz: the rms misfit stays under its 2 dB limit, but around the resonance the
    model is off by far more than the 6 dB local limit (|residual| averaged over 9 points). describes_data had
    judged the rms alone and said true; now false (exit 1), the warning naming the missing mode and where."""
    omega, response = measurement()
    path = write_csv(tmp_path / "second.csv", omega, second_resonance(omega, response))
    result = runner.invoke(app, ["identify", str(path), "--fix", "cs=0.05", "-f", "json"])
    fit = json.loads(result.stdout)["fit"]
    assert result.exit_code == 1 and fit["rms_error_db"] < 2.0 and fit["local_error_db"] > 6.0
    assert fit["describes_data"] is False and 120 < fit["local_error_frequency_hz"] < 140
    assert "a mode the two-mass model lacks, such as a second resonance" in result.stderr


def test_the_first_error_names_the_missing_mode_not_cs(tmp_path):
    """Fitted freely, a stronger second resonance (120 and 135 Hz, damping 0.03) leaves cs undetermined (exit 3);
    the first line names the local misfit (the cause), and cs comes after it."""
    omega, response = measurement()
    path = write_csv(tmp_path / "second.csv", omega, second_resonance(omega, response, 120.0, 135.0, 0.03))
    result = runner.invoke(app, ["identify", str(path)])
    lines = result.stderr.splitlines()
    assert result.exit_code == 3 and "misses the measurement locally" in lines[0] and "second resonance" in lines[0]
    assert any(line.startswith("cs is not determined") for line in lines[1:])


def test_a_missing_lag_is_named_first_and_no_wider_sweep_is_suggested(tmp_path):
    """Data with a torque lag of 0.5 ms fitted without --with-lag: the phase misfit grows to the top of the band;
    the first line says so and suggests --with-lag, and no line suggests widening the sweep."""
    omega, response = measurement(lag=LAG)
    result = runner.invoke(app, ["identify", str(write_csv(tmp_path / "lag.csv", omega, response))])
    first = result.stderr.splitlines()[0]
    assert result.exit_code == 3 and "torque lag or a delay the model lacks" in first and "--with-lag" in first
    assert "widen the sweep" not in result.stderr
