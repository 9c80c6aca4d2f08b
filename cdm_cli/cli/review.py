"""`-f html`: the review page of design, tune, vary, simulate and identify, put together from the
report's data (report.html formats it) and its figures (plots.review draws them as inline SVG)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..spec import SpecText


def spec_source(spec: Path | SpecText) -> SpecText:
    """The spec read once, its text for the page and the API (standard input cannot be read twice)."""
    from ..api import spec_text

    return spec_text(spec)


def _version() -> str:
    from .. import __version__

    return __version__


def design_page(report, spec: SpecText | None, curves=None) -> str:
    """The design review of `cdm design -f html`."""
    from ..plots.review import review_figures, svg_markup
    from ..report.html import design_page as page

    data = report.to_dict()
    ideal, drive = curves if curves is not None else report.curves()
    figures = svg_markup(review_figures(data, ideal, drive))
    return page(data, figures, spec.text if spec else None, spec.name if spec else "<data>", _version())


def other_page(
    title: str,
    subtitle: str,
    met: bool,
    headline: str,
    renderables: list,
    figures: list,
    source: SpecText | str | None,
    warnings=(),
    hook: str = "",
    origin: str = "Read from",
) -> str:
    """The page of tune, vary, simulate or identify: figures are (key, caption, matplotlib Figure)."""
    from ..plots.review import svg_markup
    from ..report.html import report_page

    if source is None or isinstance(source, str):  # a name, not a SpecText
        text, name = None, source or "<data>"
    else:
        text, name = source.text, source.name
    return report_page(
        title, subtitle, met, headline, renderables, svg_markup(figures), text, name, _version(), warnings, hook, origin
    )


def tune_page(report, source: Path | SpecText, objective: str) -> str:
    """The review of the tuned design (`cdm tune -f html`): the design review of the tuned design, ideal
    plant and drive as built, with the trade-off of the search and the nominal design beside it."""
    from ..plots.figures import draw_trade_off
    from ..plots.review import review_figures, svg_markup
    from ..report.drive import drive_tables
    from ..report.html import design_page as page
    from ..report.html import figure, rich_tables, section
    from ..report.tables import design_report_tables, tune_tables

    spec = spec_source(source)
    data = report.to_dict()
    ideal, drive = report.curves()
    result = report.tuned
    trade = svg_markup(
        [
            (
                "trade-off",
                f"Phase margin, Ms and load rise time against the free tau; objective {objective}.",
                draw_trade_off(result.trade_off, result.design.tau.value, objective, result.design.plant.normalized),
            )
        ]
    )
    search = section(
        "search",
        "The search: trade-off, nominal and tuned design",
        "".join(figure(*f) for f in trade)
        + rich_tables(drive_tables(data) + tune_tables(data)[len(design_report_tables(data)) :]),
    )
    figures = svg_markup(review_figures(data, ideal, drive))
    return page(data, figures, spec.text, spec.name, _version(), extra=[search], command="cdm tune")


def simulate_page(report, data: dict, spec: SpecText) -> str:
    """`cdm simulate -f html`: the run's verdict, traces with the zoom on the load step, and its table."""
    from ..plots.drive import draw_simulation
    from ..report.drive import simulation_tables

    problems = report.problems
    headline = (
        "MET: the loop on the drive as built is stable and the drive holds the load"
        if not problems
        else "NOT MET: " + "; ".join(problems)
    )
    figures = [
        (
            "simulation",
            "Speeds and torques of the run on the drive as built, with a zoom on the load step.",
            draw_simulation(data),
        )
    ]
    return other_page(
        f"Simulation: {data['name'] or spec.name}",
        f"{data['controller']} on the drive as built (cdm simulate)",
        not problems,
        headline,
        simulation_tables(data),
        figures,
        spec,
        report.warnings,
    )


def identify_page(report, data: dict, figure, identified: str, source: str) -> str:
    """`cdm identify -f html`: whether the fit describes the measurement, the measured and fitted
    response, the tables, and the identified spec."""
    from ..api import spec_text
    from ..report.identify import identify_tables

    fit = data["fit"]
    met = bool(fit["describes_data"])
    headline = (
        f"{'MET' if met else 'NOT MET'}: the fitted model {'describes' if met else 'misses'} the measurement "
        f"(rms error {fit['rms_error_db']:.3g} dB, {fit['rms_error_deg']:.3g} deg)"
    )
    figures = [("fit", "Measured and fitted frequency response of the drive, with the residuals.", figure)]
    return other_page(
        f"Identification: {source}",
        "two-mass model fitted to a measured frequency response (cdm identify); the spec shown is the one identified",
        met,
        headline,
        identify_tables(data),
        figures,
        spec_text(identified, source),
        report.warnings,
        origin="Identified from",
    )


def vary_page(review, spec: SpecText) -> str:
    """`cdm vary -f html`: the share of drives that meet the spec, ideal and as built, the plant and
    what is varied, the robustness cloud, the worst cases, the first rows, the warnings and the spec."""
    from ..plots.drive import change_panel, robustness_cloud_panel
    from ..plots.figures import fixed_margins, new_figure
    from ..plots.review import svg_markup
    from ..report.drive import vary_row_tables
    from ..report.html import vary_page as page

    meta, summary = review.meta, review.summary
    cloud, axis = new_figure(figsize=(7.0, 4.6))
    unstable = robustness_cloud_panel(axis, review.points, meta, summary)
    fixed_margins(cloud, left=0.7, right=0.2, bottom=0.55, top=0.35)
    against, axis = new_figure(figsize=(7.0, 3.8))
    change_panel(axis, review.points, meta)
    fixed_margins(against, left=0.7, right=0.2, bottom=0.55, top=0.35)
    figures = [
        (
            "cloud",
            "Robustness cloud: phase margin against Ms, one dot per drive, ideal plant and drive as built, the "
            f"spec's limits dashed and the worst drives ringed; unstable, not drawn: {', '.join(unstable)}.",
            cloud,
        ),
        ("change", f"Phase margin against the change of {meta['parameters'][0]['name']}.", against),
    ]
    data = {
        "meta": meta,
        "summary": summary,
        "all_met": review.all_met,
        "ideal_met": review.ideal_met,
        "as_built_met": review.as_built_met,
        "sampled_met": review.sampled_met,
        "form": review.form,
        "nominal": review.nominal,
        "gains": review.gains,
    }
    rows = vary_row_tables(meta, list(review.rows), summary["rows"])
    warnings = [f"fails: {line}" for line in review.failures]
    failing = summary["rows"] - summary["met"]
    if failing > len(review.failures):
        warnings.append(f"... {failing} of {summary['rows']} drives fail in all; --format csv or json lists every row")
    return page(data, svg_markup(figures), rows, warnings, spec.text, spec.name, _version())
