"""The pictures' content: panels, curves, labels with units, legends, and a layout that fits.

The figures are built with the plots modules' draw_* functions, which return the
laid-out matplotlib Figure that the *_figure functions save; the curves are
compared with the result objects they were drawn from.
"""

from __future__ import annotations

import ast
import math
import re
from pathlib import Path

import numpy as np
import pytest

from cdm_cli import api
from cdm_cli.plots.figures import draw_design, draw_loop, draw_sweep, new_figure, plain_log_labels, save_figure

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"

# Superscript digits and minus of the plain log labels, back to ASCII.
_FROM_SUPERSCRIPT = str.maketrans("\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079", "-0123456789")


def _design(spec: str):
    report = api.design(SPECS / spec)
    curves, drive = report.curves()
    return report, report.to_dict(), curves, drive


def _panels(figure) -> dict:
    """Each panel's main axes by its title (twin axes have none)."""
    return {axes.get_title(): axes for axes in figure.axes if axes.get_title()}


def _line(axes, label: str):
    matches = [line for line in axes.get_lines() if line.get_label() == label]
    assert len(matches) == 1, f"{label!r} among {[line.get_label() for line in axes.get_lines()]}"
    return matches[0]


def _twin(figure, axes):
    """The twinx of `axes`: the other axes in the same grid cell."""
    cell = axes.get_subplotspec()
    others = [
        a
        for a in figure.axes
        if a is not axes and a.get_subplotspec().rowspan == cell.rowspan and a.get_subplotspec().colspan == cell.colspan
    ]
    assert len(others) == 1
    return others[0]


def _legend_texts(axes) -> list[str]:
    legend = axes.get_legend()
    assert legend is not None, axes.get_title()
    return [text.get_text() for text in legend.get_texts()]


@pytest.fixture(scope="module")
def benchmark_design():
    report, data, curves, drive = _design("benchmark-drive.yaml")
    return data, curves, draw_design(curves, data, drive)


@pytest.fixture(scope="module")
def measured_design():
    report, data, curves, drive = _design("measured-drive.yaml")
    return data, curves, drive, draw_design(curves, data, drive)


DESIGN_PANELS = {
    "reference step (Fig. 9)",
    "load-torque step of 1 N m at t = 0",
    "Bode plot of the loop L (35), Fig. 11",
    "Nyquist plot of L near -1 (w > 0)",
    "sensitivity S and T (36), Fig. 12",
    "coefficient diagram of (19), normalized",
}


def test_design_figure_has_its_panels_and_a_title_inside_the_canvas(benchmark_design):
    data, curves, figure = benchmark_design
    panels = _panels(figure)
    assert set(panels) == (DESIGN_PANELS - {"reference step (Fig. 9)"}) | {"reference step (Fig. 9), ideal plant"}
    # step, load step, |L|, arg L, Nyquist, |S| |T|, the diagram and its right-hand ratio axis
    assert len(figure.axes) == 8
    assert figure.get_suptitle() == f"m-ipd design: benchmark-drive (q = {data['plant']['q']:.4g})"


def test_design_figure_shows_the_drive_as_built_beside_the_ideal_plant(measured_design):
    """measured-drive has damping, a torque lag and a delay: every panel but the diagram draws the
    loop as built (dashed) beside the ideal one, from the curves of the report."""
    data, curves, drive, figure = measured_design
    panels = _panels(figure)
    assert "drive as built dashed" in figure.get_suptitle()
    step = panels["reference step (Fig. 9)"]
    np.testing.assert_array_equal(_line(step, "load speed, ideal").get_ydata(), curves.load)
    np.testing.assert_array_equal(_line(step, "load speed, as built").get_ydata(), drive.step_actual.load)
    load = panels["load-torque step of 0.5 N m at t = 0"]
    np.testing.assert_array_equal(_line(load, "load speed, as built").get_ydata(), drive.load_step["actual"].load)
    np.testing.assert_array_equal(_line(load, "drive speed, ideal").get_ydata(), drive.load_step["ideal"].drive)
    bode = panels["Bode plot of the loop L (35), Fig. 11"]
    np.testing.assert_allclose(
        _line(bode, "|L|, as built").get_ydata(), 20 * np.log10(np.abs(drive.loop_actual)), rtol=1e-12
    )
    nyquist = panels["Nyquist plot of L near -1 (w > 0)"]
    for name, key in (("ideal", "robustness"), ("as built", None)):
        r = data[key] if key else data["actual"]["robustness"]
        labels = _legend_texts(nyquist)
        assert f"PM {name} = {r['phase_margin_deg']:.3g} deg" in labels
        assert f"GM {name} = {r['gain_margin']:.3g}: L = -1/GM" in labels
        assert f"Ms {name} = {r['ms']:.3g}: |1 + L| = 1/Ms" in labels


def test_design_figure_legends_name_every_labelled_line(measured_design):
    """Legends complete: each line with a label of its own is in the legend of its grid cell (a twin
    axis shares the legend of the axes it is drawn on)."""
    *_, figure = measured_design
    legends: dict = {}
    for axes in figure.axes:
        cell = axes.get_subplotspec()
        if axes.get_legend() is not None:
            legends.setdefault((cell.rowspan.start, cell.colspan.start), set()).update(_legend_texts(axes))
    for axes in figure.axes:
        cell = axes.get_subplotspec()
        labelled = [line.get_label() for line in axes.get_lines() if not line.get_label().startswith("_")]
        assert set(labelled) <= legends.get((cell.rowspan.start, cell.colspan.start), set()), axes.get_title()


def test_design_margins_are_marked_where_the_report_puts_them(measured_design):
    """The phase-margin dot sits at the crossing frequency, PM above the -180 deg line of the phase
    curve there; the gain-margin dot at -20 log10(GM) dB at the phase crossing; the Nyquist points on
    the unit circle at PM - 180 deg, and at -1/GM."""
    data, curves, drive, figure = measured_design
    panels = _panels(figure)
    nyquist = panels["Nyquist plot of L near -1 (w > 0)"]
    bode = panels["Bode plot of the loop L (35), Fig. 11"]
    for name, r in (("ideal", data["robustness"]), ("as built", data["actual"]["robustness"])):
        pm, gm = r["phase_margin_deg"], r["gain_margin"]
        point = _line(nyquist, f"PM {name} = {pm:.3g} deg")
        np.testing.assert_allclose(
            [point.get_xdata()[0], point.get_ydata()[0]],
            [math.cos(math.radians(pm - 180)), math.sin(math.radians(pm - 180))],
            atol=1e-12,
        )
        assert _line(nyquist, f"GM {name} = {gm:.3g}: L = -1/GM").get_xdata()[0] == pytest.approx(-1 / gm, rel=1e-12)
        dot = _line(bode, f"GM {name}: {20 * math.log10(gm):.3g} dB at {r['gain_margin_frequency_rad_s']:.3g}")
        assert dot.get_ydata()[0] == pytest.approx(-20 * math.log10(gm), rel=1e-12)
        loop = curves.loop if name == "ideal" else drive.loop_actual
        w = curves.omega
        # |L| at the reported phase crossing, interpolated on the drawn grid, is 1/GM (to the grid's 2 %)
        assert 20 * np.log10(np.interp(r["gain_margin_frequency_rad_s"], w, np.abs(loop))) == pytest.approx(
            -20 * math.log10(gm), abs=0.2
        )


def test_a_normalized_design_is_labelled_normalized():
    _, data, curves, drive = _design("paper-q08.yaml")
    assert data["plant"]["form"] != "physical"
    panels = _panels(draw_design(curves, data, drive))
    assert panels["reference step (Fig. 9), ideal plant"].get_xlabel() == "time (normalized, w_a = 1)"
    assert panels["sensitivity S and T (36), Fig. 12"].get_xlabel() == "frequency (normalized, w_a = 1)"


def test_design_diagram_draws_the_coefficients_highest_power_on_the_left(benchmark_design):
    data, curves, figure = benchmark_design
    diagram = _panels(figure)["coefficient diagram of (19), normalized"]
    coefficients = _line(diagram, "a_i of P")
    a = np.asarray(curves.closed_loop, dtype=float)[::-1]  # a_0 .. a_n
    np.testing.assert_array_equal(coefficients.get_xdata(), np.arange(a.size))
    np.testing.assert_array_equal(coefficients.get_ydata(), np.abs(a))
    left, right = diagram.get_xlim()
    assert left > right  # the order runs downwards: a_n on the left
    ratios = _twin(figure, diagram)
    np.testing.assert_array_equal(_line(ratios, "gamma_i").get_ydata(), data["gamma"])
    np.testing.assert_array_equal(_line(ratios, "gamma_i* (stability limit)").get_ydata(), curves.gamma_star)
    tau = data["tau"]["value"]
    np.testing.assert_array_equal(_line(ratios, f"tau = {tau:.4g}").get_ydata(), [1.0, tau])


def _cells(figure, renderer) -> list:
    """The tight box of each grid cell (an axes with its twin, labels, ticks, title, legend), in pixels."""
    from matplotlib.transforms import Bbox

    cells: dict = {}
    for axes in figure.axes:
        spec = axes.get_subplotspec()
        key = (spec.rowspan.start, spec.colspan.start)
        cells.setdefault(key, []).append(axes.get_tightbbox(renderer))
    return [Bbox.union(boxes) for boxes in cells.values()]


@pytest.mark.parametrize(
    "spec", ["benchmark-drive.yaml", "measured-drive.yaml", "paper-q08.yaml", "ip-q02.yaml", "paper-q025.yaml"]
)
def test_design_fixed_margins_keep_every_panel_on_the_canvas_and_apart(spec):
    """The design figure has fixed margins (no tight_layout): on the example specs, physical,
    measured and normalized, m-IPD and IP, every label, title and legend stays inside the figure,
    the panels do not overlap each other, and none overlaps the title."""
    _, data, curves, drive = _design(spec)
    figure = draw_design(curves, data, drive)
    plain_log_labels(figure)
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    canvas = figure.bbox
    cells = _cells(figure, renderer)
    assert len(cells) == 7
    title = figure._suptitle.get_window_extent(renderer)
    assert canvas.x0 <= title.x0 and title.x1 <= canvas.x1 and title.y1 <= canvas.y1
    for k, cell in enumerate(cells):
        assert canvas.x0 <= cell.x0 and cell.x1 <= canvas.x1 and canvas.y0 <= cell.y0 and cell.y1 <= canvas.y1, (
            k,
            cell,
        )
        assert not cell.overlaps(title)
        for other in cells[k + 1 :]:
            assert not cell.overlaps(other), (cell, other)


def _label_value(text: str) -> float:
    """'0.01', '300', '10⁻⁴' or '4 × 10⁵' -> the number it stands for; plain numbers only within
    plots.PLAIN_RANGE, powers of ten only outside it."""
    from cdm_cli.plots.figures import PLAIN_RANGE

    if re.fullmatch(r"[\d.]+", text):
        assert PLAIN_RANGE[0] <= float(text) < PLAIN_RANGE[1], text
        return float(text)
    match = re.fullmatch(r"(?:([\d.]+)\u2009\u00d7\u2009)?10([\u207b\u2070-\u2079\u00b9\u00b2\u00b3]+)", text)
    assert match, repr(text)
    coefficient = float(match.group(1) or 1)
    value = coefficient * 10.0 ** int(match.group(2).translate(_FROM_SUPERSCRIPT))
    assert not PLAIN_RANGE[0] <= value < PLAIN_RANGE[1], text
    return value


@pytest.mark.parametrize("limits", [(0.45, 4.2), (0.03, 1.2), (1.0, 2.56e4), (1e-7, 1e5), (0.2, 0.6)])
def test_plain_log_labels_label_the_same_ticks_as_matplotlib_with_the_same_values(limits):
    """Against matplotlib's own LogFormatterSciNotation on the same axis: the same ticks carry a
    label (decades, and 2, 3, ... x 10^n when few decades are shown), each label reads back as its
    tick's value, and none is mathtext."""

    def labels(plain: bool) -> list[tuple[float, str]]:
        figure, axes = new_figure(figsize=(4, 6))
        axes.set_yscale("log")
        axes.set_ylim(*limits)
        if plain:
            plain_log_labels(figure)
        figure.canvas.draw()
        ticks = axes.yaxis.get_major_ticks() + axes.yaxis.get_minor_ticks()
        low, high = limits
        return sorted(
            (t.get_loc(), t.label1.get_text()) for t in ticks if low <= t.get_loc() <= high and t.label1.get_text()
        )

    reference, plain = labels(False), labels(True)
    assert [loc for loc, _ in plain] == [loc for loc, _ in reference]
    assert plain, "at least one labelled tick"
    for loc, text in plain:
        assert "$" not in text
        assert math.isclose(_label_value(text), loc, rel_tol=1e-9), (loc, text)


def test_design_figure_is_written_at_the_stated_size(tmp_path, benchmark_design):
    from PIL import Image

    from cdm_cli.api import design
    from cdm_cli.plots.figures import DPI, design_figure

    data, _, _ = benchmark_design
    curves, drive = design(SPECS / "benchmark-drive.yaml").curves()
    picture = tmp_path / "design.png"
    design_figure(curves, drive, data, picture)
    with Image.open(picture) as image:
        assert image.format == "PNG"
        assert image.size == (12 * DPI, 14 * DPI)
    vector = tmp_path / "design.svg"
    design_figure(curves, drive, data, vector)
    text = vector.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text


def test_save_figure_leaves_no_layout_engine_to_rerun():
    """fit_layout's figures are laid out once: savefig would lay out and measure a figure again
    if a layout engine, even tight_layout's placeholder, were left on it."""
    from cdm_cli.plots.figures import fit_layout

    figure, axes = new_figure(figsize=(4, 3))
    axes.plot([0, 1], [0, 1])
    fit_layout(figure)
    assert figure.get_layout_engine() is None


def test_loop_figure_draws_the_loop_of_the_spec():
    report = api.loop(SPECS / "pid-paper001-loop.yaml")
    data = report.to_dict()
    figure = draw_loop(data, None)
    panels = _panels(figure)
    bode = panels["loop L = Bc Bp / (Ac Ap)"]
    magnitude = _line(bode, "|L|")
    w = magnitude.get_xdata()
    loop = np.polyval(data["bc_bp"], 1j * w) / np.polyval(data["ac_ap"], 1j * w)
    np.testing.assert_allclose(magnitude.get_ydata(), 20 * np.log10(np.abs(loop)), rtol=1e-12)
    diagram = panels["coefficient diagram of P"]
    np.testing.assert_array_equal(
        _line(diagram, "a_i of P").get_ydata(), np.abs(np.asarray(data["coefficients"], float)[::-1])
    )
    response = panels["reference step response Ba Bp / P"]
    assert response.texts[0].get_text() == "unstable: no step response"  # step None: nothing drawn
    assert (response.get_xlabel(), response.get_ylabel()) == ("time [s]", "y / r")


def test_sweep_figure_draws_the_columns_against_q():
    report = api.sweep_q(points=12)
    columns, meta = report.columns(), report.meta()
    figure = draw_sweep(columns, meta, "q", report.label)
    panels = _panels(figure)
    tau = panels["time constants (Fig. 8)"]
    for label, name in (("tau1 (32)", "tau1"), ("tau2 (32), used", "tau2")):
        np.testing.assert_array_equal(_line(tau, label).get_xdata(), columns["q"])
        np.testing.assert_array_equal(_line(tau, label).get_ydata(), columns[name])
    gains = panels["m-IPD gains (Fig. 14)"]
    for name in ("Kp", "Ki", "Kd", "Td"):
        np.testing.assert_array_equal(_line(gains, f"{name}*").get_ydata(), columns[name])
    robustness = panels["robustness of the loop (35)"]
    np.testing.assert_array_equal(_line(robustness, "phase margin").get_ydata(), columns["phase_margin_deg"])
    assert robustness.get_ylabel() == "phase margin [deg]"
    assert robustness.get_xlabel() == report.label


def test_sweep_figure_marks_the_rows_that_miss_the_spec_and_draws_its_limits():
    """benchmark-drive (target 0.05 s, overshoot 2 %, phase margin 15 deg) swept over Jl: the rows
    with a design whose `met` is false are marked at their Jl, and the phase margin limit is drawn."""
    report = api.sweep_q(str(SPECS / "benchmark-drive.yaml"), param="Jl", bounds=(0.001, 0.012), points=12)
    columns, meta = report.columns(), report.meta()
    missed = columns["feasible"] & ~columns["met"]
    assert missed.any() and columns["met"].any()  # both kinds of rows, so the marks can be wrong
    robustness = _panels(draw_sweep(columns, meta, "Jl", report.label))["robustness of the loop (35)"]
    np.testing.assert_array_equal(_line(robustness, "misses the spec").get_xdata(), columns["Jl"][missed])
    limit = _line(robustness, "required phase margin >= 15 deg")
    assert list(limit.get_ydata()) == [15.0, 15.0]


def test_no_plots_module_imports_a_private_name_of_another():
    """The shared drawing helpers have public names (plots/figures.py); a private name stays in its module."""
    paths = sorted((ROOT / "cdm_cli" / "plots").glob("*.py"))
    assert len(paths) >= 4
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                private = [alias.name for alias in node.names if alias.name.startswith("_")]
                assert not private, f"{path.name} imports {private} from .{node.module}"


def test_save_figure_writes_the_figure_it_is_given(tmp_path):
    """The written PNG has the pixels of the figure drawn in memory: a filled red square."""
    from PIL import Image

    figure, axes = new_figure(figsize=(2, 2))
    figure.patch.set_facecolor("red")
    axes.set_axis_off()
    picture = tmp_path / "red.png"
    save_figure(figure, picture, dpi=50)
    with Image.open(picture) as image:
        pixels = np.asarray(image.convert("RGB"))
    assert pixels.shape == (100, 100, 3)
    assert np.all(pixels == [255, 0, 0])


def test_identify_figure_draws_the_measurement_and_the_fit_within_the_canvas():
    """Measured and fitted magnitude in dB against Hz, the residuals beneath, and a title that
    fits the figure's width even with the lag and the delay in it."""
    from cdm_cli.core.drive.identify import fit_curves, fit_drive
    from cdm_cli.io.frf import parse_columns, read_frf
    from cdm_cli.plots.identify import draw_identify
    from cdm_cli.report.identify import identify_to_dict

    measured = read_frf(SPECS / "drive-frf.csv", parse_columns(None))
    fit = fit_drive(measured.omega, measured.response, True, True, {})
    data = identify_to_dict(fit, measured.source, float(measured.omega[0]), float(measured.omega[-1]))
    curves = fit_curves(fit, measured.omega, measured.response)
    figure = draw_identify(curves, data)
    magnitude = figure.axes[0]
    hz = curves.omega / (2 * math.pi)
    np.testing.assert_allclose(_line(magnitude, "measured").get_xdata(), hz, rtol=1e-15)
    np.testing.assert_allclose(
        _line(magnitude, "measured").get_ydata(), 20 * np.log10(np.abs(curves.measured)), rtol=1e-12
    )
    np.testing.assert_allclose(
        _line(magnitude, "fitted model").get_ydata(), 20 * np.log10(np.abs(curves.model)), rtol=1e-12
    )
    np.testing.assert_array_equal(figure.axes[1].get_lines()[0].get_ydata(), curves.residual_db)
    assert figure.axes[-1].get_xlabel() == "frequency (Hz)"
    title_text = figure.get_suptitle()
    assert f"lag {1e3 * data['actuator']['torque_lag_s']:.3g} ms" in title_text
    assert f"delay {1e3 * data['sensor']['delay_s']:.3g} ms" in title_text
    figure.canvas.draw()
    title = figure._suptitle.get_window_extent(figure.canvas.get_renderer())
    assert figure.bbox.x0 <= title.x0 and title.x1 <= figure.bbox.x1


def test_a_variation_with_every_loop_unstable_draws_titles_and_no_legend():
    """cdm vary --plot where no loop is stable: the axes say what was varied, the title names the
    unstable values, and no empty legend (with its warning) is drawn."""
    import warnings

    from cdm_cli.plots.figures import draw_loop_variation

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        figure = draw_loop_variation([], ["y1"], "k", unstable=["k = 0.001", "k = 0.01"])
    axes = figure.axes
    assert [a.get_title() for a in axes] == [
        "y1 for a unit reference step, k varied",
        "u for a unit reference step, k varied",
    ]
    assert all(a.get_legend() is None for a in axes)
    assert "k = 0.001, k = 0.01" in figure._suptitle.get_text()


def test_tune_ms_axis_spanning_decades_stays_logarithmic_in_plain_numbers():
    from cdm_cli.plots.figures import draw_trade_off

    result = api.tune(SPECS / "q08-free-gamma4.yaml").tuned
    figure = draw_trade_off(result.trade_off, result.design.tau.value, "phase-margin", True)
    top = figure.axes[0]
    ms = _twin(figure, top)
    assert ms.get_yscale() == "log"
    plain_log_labels(figure)
    figure.canvas.draw()
    labels = [t.get_text() for t in ms.get_yticklabels() if t.get_text()]
    assert labels and all("\u00d7" not in t for t in labels), labels
    assert "Ms" in _legend_texts(top)


def test_a_long_reproduce_title_is_wrapped_inside_the_canvas():
    """Fig. 12 of paper 000 in one column: its title ran off both sides of the canvas."""
    from cdm_cli.plots.reproduction import draw_panels
    from cdm_cli.reproduction.papers import Panel, Series

    title = "Fig. 12 of paper000: Bode magnitude of the complementary sensitivity with various q"
    panel = Panel(
        title="|T(jw)| of (36)", x_label="w", y_label="|T| [dB]", series=(Series("q = 0.25", (0.1, 1.0), (0.0, 1.0)),)
    )
    figure = draw_panels([panel], title, columns=1)
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    box = figure._suptitle.get_window_extent(renderer)
    assert figure.bbox.x0 <= box.x0 and box.x1 <= figure.bbox.x1 and box.y1 <= figure.bbox.y1
    assert not box.overlaps(figure.axes[0].get_tightbbox(renderer))
    assert figure.get_suptitle().replace("\n", " ") == title


def test_simulate_figure_zooms_on_the_load_step():
    """At a reference of 100 rad/s the load step's dip of about 1.6 rad/s was squashed: a third panel
    shows the speeds from the load step on, on a scale of their own."""
    from cdm_cli.plots.drive import draw_simulation

    data = api.simulate(SPECS / "measured-drive.yaml", reference=100.0).to_dict()
    figure = draw_simulation(data)
    zoom = next(a for a in figure.axes if a.get_title().startswith("zoom on the load step"))
    at = data["scenario"]["load_at_s"]
    low, high = zoom.get_xlim()
    assert low < at < high and high - low < 0.5 * data["scenario"]["duration_s"]
    load = np.asarray(_line(zoom, "m-ipd: load speed").get_ydata())
    dip = data["metrics"]["disturbance"]["load"]["peak_deviation"]
    assert 100.0 - load.min() == pytest.approx(dip, rel=0.02)  # the reported peak is inside the window
    bottom, top = zoom.get_ylim()
    assert top - bottom < 5 * dip  # a scale of its own: the full panel spans 100 rad/s


def _vary_run(spec: str, params: dict, points: int = 3):
    """The (Ms, PM) points, meta and summary of a `cdm vary` grid, as the command hands them to the picture."""
    setup = api.vary_plan(SPECS / spec, params=params, points=points)
    run = api.VaryRun(setup, None, keep_points=True)
    rows = [row for block in run.row_blocks() for row in block]
    return run.points, run.meta(), run.summary_dict(), rows


@pytest.mark.parametrize("spec", ["measured-drive.yaml", "drive-as-built.yaml"])
def test_vary_cloud_names_ms_in_its_legend_plain_numbers_and_limits_inside(spec):
    """`cdm vary --plot`: the cloud's legend names the largest Ms of each loop and the row that gives it
    (a spec without ms_max had no Ms entry at all), the Ms axis reads in plain numbers with no offset, the
    spec's limits lie inside the frame (ms_max = 5 had sat on its right edge) and the title on the canvas."""
    from cdm_cli.plots.drive import draw_vary_drive

    points, meta, summary, rows = _vary_run(spec, {"Jl": (-0.2, 0.2), "delay_s": (0.0, 1.0)})
    figure = draw_vary_drive(points, meta, summary)
    cloud = next(a for a in figure.axes if a.get_title().startswith("phase margin against Ms"))
    labels = _legend_texts(cloud)
    for loop, name in (("ideal", "ideal plant (9)"), ("as_built", "drive as built")):
        # the largest Ms, read from the rows independently of the summary
        index = max(range(len(rows)), key=lambda k: rows[k][f"{loop}_ms"])
        value = rows[index][f"{loop}_ms"]
        assert f"largest Ms, {name}: {value:.4g} (row {index})" in labels, labels
    figure.canvas.draw()
    ticks = [t.get_text() for t in cloud.get_xticklabels() if t.get_text()]
    assert ticks and all(re.fullmatch(r"[\d.]+", t) for t in ticks), ticks
    assert cloud.xaxis.get_offset_text().get_text() == ""
    low, high = cloud.get_xlim()
    if "ms_max" in meta["requirements"]:
        assert low < meta["requirements"]["ms_max"] < high - 0.01 * (high - low)
        bottom, top = cloud.get_ylim()
        assert bottom + 0.01 * (top - bottom) < meta["requirements"]["phase_margin_min_deg"] < top
    renderer = figure.canvas.get_renderer()
    box = figure._suptitle.get_window_extent(renderer)
    assert figure.bbox.x0 <= box.x0 and box.x1 <= figure.bbox.x1 and box.y1 <= figure.bbox.y1


@pytest.mark.parametrize("spec", ["q08-free-gamma4.yaml", "measured-drive.yaml"])
def test_tune_trade_off_legends_name_every_curve_drawn(spec):
    """`cdm tune --plot`: the lower panel's points that meet the constraints (blue) and the dashed line of
    the chosen tau had no legend entry; every line with data on a panel (or its Ms twin) is in its legend."""
    from cdm_cli.plots.figures import draw_trade_off

    result = api.tune(SPECS / spec).tuned
    figure = draw_trade_off(result.trade_off, result.design.tau.value, "phase-margin", result.design.plant.normalized)
    legends = {}
    for axes in figure.axes:
        if axes.get_legend() is not None:
            legends[axes.bbox.bounds] = set(_legend_texts(axes))
    assert len(legends) == 2, "both panels have a legend"
    for axes in figure.axes:
        drawn = [line for line in axes.get_lines() if len(line.get_xdata())]
        assert drawn
        for line in drawn:
            assert line.get_label() in legends[axes.bbox.bounds], (axes.get_ylabel(), line.get_label())


def test_a_large_robustness_cloud_keeps_every_dot_in_a_page_of_bounded_size():
    """100,000 drives: each keeps its dot, drawn into one inline raster image, so that the page's SVG stays
    small (as SVG elements, some 150 bytes per dot: about 30 MB for the two figures)."""
    from cdm_cli.plots.drive import change_panel, robustness_cloud_panel
    from cdm_cli.plots.review import figure_svg

    rng = np.random.default_rng(1)
    count = 100_000
    ms = 3.0 + rng.random(count)
    pm = 30.0 - 5 * (ms - 3.0) + rng.normal(0, 0.3, count)
    points = {"ideal": list(zip(ms, pm)), "as_built": list(zip(ms + 1.0, pm - 2.0)), "change": list(rng.random(count))}
    meta = {"parameters": [{"name": "Jl"}], "requirements": {"ms_max": 5.0, "phase_margin_min_deg": 17.0}}
    sizes = []
    for panel in (robustness_cloud_panel, change_panel):
        figure, axis = new_figure(figsize=(7.0, 4.6))
        panel(axis, points, meta)
        assert sum(len(c.get_offsets()) for c in axis.collections) == 2 * count  # every drive drawn, both loops
        svg = figure_svg(figure, panel.__name__, "cloud")
        assert svg.count("data:image/png;base64,") >= 1
        sizes.append(len(svg))
    assert max(sizes) < 1_000_000, sizes
