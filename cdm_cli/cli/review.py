"""`-f html`: the review page of design, tune, vary, simulate and identify, put together from the
report's data (report.html formats it) and its figures (plots_review draws them as inline SVG)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Optional, Union

if TYPE_CHECKING:
    from ..spec import SpecText


def spec_source(spec: Path) -> "SpecText":
    """The spec read once, its text for the page and the API (standard input cannot be read twice)."""
    from ..spec import SpecText

    return SpecText.read(spec)


def _version() -> str:
    from .. import __version__

    return __version__


def design_page(report, spec: Optional["SpecText"], curves=None) -> str:
    """The design review of `cdm design -f html`."""
    from ..plots_review import review_figures, svg_markup
    from ..report.html import design_page as page

    data = report.to_dict()
    ideal, drive = curves if curves is not None else report.curves()
    figures = svg_markup(review_figures(data, ideal, drive))
    return page(data, figures, spec.text if spec else None, spec.name if spec else "<data>", _version())


def other_page(title: str, subtitle: str, met: bool, headline: str, renderables: list, figures: list,
               source: Union["SpecText", str, None], warnings=(), hook: str = "") -> str:
    """The page of tune, vary, simulate or identify: figures are (key, caption, matplotlib Figure)."""
    from ..plots_review import svg_markup
    from ..report.html import report_page
    from ..spec import SpecText

    text = source.text if isinstance(source, SpecText) else None
    name = source.name if isinstance(source, SpecText) else (source or "<data>")
    return report_page(title, subtitle, met, headline, renderables, svg_markup(figures), text, name, _version(),
                       warnings, hook)
