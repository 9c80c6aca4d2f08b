"""`reproduce` (``cdm reproduce``): a paper's printed numbers recomputed and compared, and its
report.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ArgumentError
from ._shared import _json_data


# -- cdm reproduce --------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReproductionReport:
    """A paper's printed numbers recomputed and compared, as ``cdm reproduce`` reports them.

    Attributes
    ----------
    paper : str
        ``paper000`` or ``paper001``.
    figures : tuple of FigurePlan
        The paper's figures that are computations (file, figure, caption).
    skipped : tuple of (str, str)
        The figures not drawn (block diagrams, sketches), and why.
    entries : tuple of Entry
        One per printed number: printed, computed, whether they agree, the rule and a note.
    """

    paper: str
    figures: tuple[Any, ...]
    skipped: tuple[tuple[str, str], ...]
    entries: tuple[Any, ...]

    @property
    def unexpected(self) -> tuple[Any, ...]:
        """The entries that disagree where the paper is right, or a known misprint that no longer shows."""
        return tuple(e for e in self.entries if not e.expected)

    def to_dict(self) -> dict[str, Any]:
        """numbers.json, as ``cdm reproduce`` writes it (and prints with ``-f json``)."""
        from ..reproduction.papers import summary

        return _json_data(summary(self.paper, self.figures, self.skipped, self.entries))


def reproduce(
    paper: str,
    folder: str | os.PathLike[str] | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> ReproductionReport:
    """Recompute every number a paper prints and compare (``cdm reproduce``); with a folder, also
    draw its computed figures as figNN.png and write numbers.json there.

    Parameters
    ----------
    paper : {'paper000', 'paper001'}
        Paper 000 (Control of Transient Response via Polynomial Method) or Paper 001
        (Controller Design for Time Domain Specifications).
    folder : str or os.PathLike, optional
        Where to write the figures and numbers.json; created if missing (its parent must
        exist). None computes the numbers only.
    progress : callable, optional
        Called with the name of each file (``"fig08.png (Fig. 8)"``, ``"numbers.json"``)
        before it is computed.

    Returns
    -------
    ReproductionReport
        ``to_dict()`` is numbers.json; ``unexpected`` the entries the command exits 1 for.

    Raises
    ------
    SpecError
        An unknown paper.
    CdmError
        The folder cannot be created or written.

    References
    ----------
    Paper 000 [000]_ and Paper 001 [001]_: every figure that is a computation and every
    number printed; agreement follows the printed digits.

    Examples
    --------
    >>> from cdm_cli import reproduce
    >>> report = reproduce("paper001")
    >>> counts = report.to_dict()["counts"]
    >>> counts["entries"] == counts["agree"] + counts["known_discrepancies"], report.unexpected
    (True, ())
    """
    from ..report.encode import to_json
    from ..reproduction.papers import PAPERS, reproduction

    if paper not in PAPERS:
        raise ArgumentError(f"{{paper}} {paper!r}: expected one of {', '.join(PAPERS)}", "paper")
    plan = reproduction(paper)
    if folder is not None:
        from ..io.files import EMPTY_PATH, is_empty_path, prepare_folder, write_file
        from ..plots.reproduction import draw_figures

        if is_empty_path(folder):  # Path('') is the current folder
            raise ArgumentError(f"{{folder}}: {EMPTY_PATH}; give a folder", "folder")
        folder = Path(folder)
        prepare_folder(folder, [f.file for f in plan.figures] + ["numbers.json"])
        draw_figures(plan.figures, paper, folder, progress)
    if progress:
        progress("numbers.json")
    report = ReproductionReport(paper, plan.figures, plan.skipped, tuple(plan.entries()))
    if folder is not None:
        write_file(folder / "numbers.json", to_json(report.to_dict()).encode("utf-8"), replace_link=True)
    return report
