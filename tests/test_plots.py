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
from cdm_cli.core.drive.assessment import design_curves
from cdm_cli.plots.figures import draw_design, draw_loop, draw_sweep, new_figure, plain_log_labels, save_figure

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"

# Superscript digits and minus of the plain log labels, back to ASCII.
_FROM_SUPERSCRIPT = str.maketrans("\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079", "-0123456789")


def _design(spec: str):
    report = api.design(SPECS / spec)
    return report, report.to_dict(), design_curves(report.design, report.assessment)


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
    others = [a for a in figure.axes if a is not axes and a.get_subplotspec().rowspan == cell.rowspan
              and a.get_subplotspec().colspan == cell.colspan]
    assert len(others) == 1
    return others[0]


def _legend_texts(axes) -> list[str]:
    legend = axes.get_legend()
    assert legend is not None, axes.get_title()
    return [text.get_text() for text in legend.get_texts()]


@pytest.fixture(scope="module")
def benchmark_design():
    report, data, curves = _design("benchmark-drive.yaml")
    return data, curves, draw_design(curves, data)


def test_design_figure_has_the_four_panels_and_their_twins(benchmark_design):
    data, curves, figure = benchmark_design
    panels = _panels(figure)
    pm = data["robustness"]["phase_margin_deg"]
    assert set(panels) == {
        "step responses (Fig. 9)",
        f"loop L (35), Fig. 11: PM = {pm:.3g} deg",
        f"T (36), Fig. 12, and S: Mt = {data['robustness']['mt']:.3g}, Ms = {data['robustness']['ms']:.3g}",
        "coefficient diagram of (19), normalized",
    }
    assert len(figure.axes) == 6  # the phase of L and the ratios have right-hand axes of their own
    assert figure.get_suptitle() == f"m-ipd design: benchmark-drive (q = {data['plant']['q']:.4g})"


def test_design_step_panel_draws_the_response_arrays_in_seconds(benchmark_design):
    data, curves, figure = benchmark_design
    step = _panels(figure)["step responses (Fig. 9)"]
    assert data["plant"]["form"] == "physical"
    for label, values in (("load speed", curves.load), ("drive speed", curves.drive)):
        line = _line(step, label)
        np.testing.assert_array_equal(line.get_xdata(), curves.time)
        np.testing.assert_array_equal(line.get_ydata(), values)
    assert (step.get_xlabel(), step.get_ylabel()) == ("time [s]", "speed / reference")
    assert _legend_texts(step) == ["load speed", "drive speed"]


def test_design_frequency_panels_draw_L_S_T_in_dB_against_rad_per_s(benchmark_design):
    data, curves, figure = benchmark_design
    panels = _panels(figure)
    bode = next(a for title, a in panels.items() if title.startswith("loop L"))
    closed = next(a for title, a in panels.items() if title.startswith("T (36)"))
    magnitude = _line(bode, "|L|")
    np.testing.assert_array_equal(magnitude.get_xdata(), curves.omega)
    np.testing.assert_allclose(magnitude.get_ydata(), 20 * np.log10(np.abs(curves.loop)), rtol=1e-12)
    phase = _twin(figure, bode)
    (phase_line,) = [line for line in phase.get_lines() if len(line.get_xdata()) == len(curves.omega)]
    np.testing.assert_allclose(phase_line.get_ydata(), np.degrees(np.angle(curves.loop)) % 360 - 360, atol=1e-9)
    assert np.all(phase_line.get_ydata() < 0) and np.all(phase_line.get_ydata() >= -360)
    for label, values in (("|T|", curves.complementary), ("|S|", curves.sensitivity)):
        np.testing.assert_allclose(_line(closed, label).get_ydata(), 20 * np.log10(np.abs(values)), rtol=1e-9, atol=1e-9)
    assert (bode.get_xscale(), closed.get_xscale()) == ("log", "log")
    assert bode.get_xlabel() == closed.get_xlabel() == "frequency [rad/s]"
    assert (bode.get_ylabel(), phase.get_ylabel(), closed.get_ylabel()) == ("|L| [dB]", "phase of L [deg]", "magnitude [dB]")
    assert _legend_texts(closed) == ["|T|", "|S|"]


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
    assert (diagram.get_yscale(), ratios.get_yscale()) == ("log", "log")
    assert diagram.get_xlabel() == "i (power of s)"
    legend = _legend_texts(diagram)
    assert {"a_i of P", "Ac Ap (plant x controller denominators)", "Bc Bp (controller x plant numerators)",
            "gamma_i", "gamma_i* (stability limit)", f"tau = {tau:.4g}"} <= set(legend)


def test_a_normalized_design_is_labelled_normalized():
    _, data, curves = _design("paper-q08.yaml")
    assert data["plant"]["form"] != "physical"
    panels = _panels(draw_design(curves, data))
    assert panels["step responses (Fig. 9)"].get_xlabel() == "time (normalized, w_a = 1)"
    bode = next(a for title, a in panels.items() if title.startswith("loop L"))
    assert bode.get_xlabel() == "frequency (normalized, w_a = 1)"


def _cells(figure, renderer) -> list:
    """The tight box of each grid cell (an axes with its twin, labels, ticks, title, legend), in pixels."""
    from matplotlib.transforms import Bbox

    cells: dict = {}
    for axes in figure.axes:
        spec = axes.get_subplotspec()
        key = (spec.rowspan.start, spec.colspan.start)
        cells.setdefault(key, []).append(axes.get_tightbbox(renderer))
    return [Bbox.union(boxes) for boxes in cells.values()]


@pytest.mark.parametrize("spec", ["benchmark-drive.yaml", "paper-q08.yaml", "ip-q02.yaml", "paper-q025.yaml"])
def test_design_fixed_margins_keep_every_panel_on_the_canvas_and_apart(spec):
    """The design figure has fixed margins (no tight_layout): on the example specs, physical and
    normalized, m-IPD and IP, every label, title and legend stays inside the figure, the panels
    do not overlap each other, and none overlaps the title."""
    _, data, curves = _design(spec)
    figure = draw_design(curves, data)
    plain_log_labels(figure)
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    canvas = figure.bbox
    cells = _cells(figure, renderer)
    assert len(cells) == 4
    title = figure._suptitle.get_window_extent(renderer)
    for k, cell in enumerate(cells):
        assert canvas.x0 <= cell.x0 and cell.x1 <= canvas.x1 and canvas.y0 <= cell.y0 and cell.y1 <= canvas.y1, (k, cell)
        assert not cell.overlaps(title)
        for other in cells[k + 1:]:
            assert not cell.overlaps(other), (cell, other)


def _label_value(text: str) -> float:
    """'10⁻²' or '4 × 10⁰' -> the number it stands for."""
    match = re.fullmatch(r"(?:([\d.]+)\u2009\u00d7\u2009)?10([\u207b\u2070-\u2079\u00b9\u00b2\u00b3]+)", text)
    assert match, repr(text)
    coefficient = float(match.group(1) or 1)
    return coefficient * 10.0 ** int(match.group(2).translate(_FROM_SUPERSCRIPT))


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
        return sorted((t.get_loc(), t.label1.get_text()) for t in ticks
                      if low <= t.get_loc() <= high and t.label1.get_text())

    reference, plain = labels(False), labels(True)
    assert [loc for loc, _ in plain] == [loc for loc, _ in reference]
    assert plain, "at least one labelled tick"
    for loc, text in plain:
        assert "$" not in text
        assert math.isclose(_label_value(text), loc, rel_tol=1e-9), (loc, text)


def test_design_figure_is_written_at_the_stated_size(tmp_path, benchmark_design):
    from PIL import Image

    from cdm_cli.plots.figures import DPI, design_figure

    data, curves, _ = benchmark_design
    picture = tmp_path / "design.png"
    design_figure(curves, data, picture)
    with Image.open(picture) as image:
        assert image.format == "PNG"
        assert image.size == (12 * DPI, 9 * DPI)
    vector = tmp_path / "design.svg"
    design_figure(curves, data, vector)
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
    np.testing.assert_array_equal(_line(diagram, "a_i of P").get_ydata(),
                                  np.abs(np.asarray(data["coefficients"], float)[::-1]))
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
    np.testing.assert_allclose(_line(magnitude, "measured").get_ydata(), 20 * np.log10(np.abs(curves.measured)), rtol=1e-12)
    np.testing.assert_allclose(_line(magnitude, "fitted model").get_ydata(), 20 * np.log10(np.abs(curves.model)), rtol=1e-12)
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
    assert [a.get_title() for a in axes] == ["y1 for a unit reference step, k varied", "u for a unit reference step, k varied"]
    assert all(a.get_legend() is None for a in axes)
    assert "k = 0.001, k = 0.01" in figure._suptitle.get_text()
