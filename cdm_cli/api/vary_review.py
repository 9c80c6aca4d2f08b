"""What the review page of ``cdm vary -f html`` shows, gathered once as the rows stream past
(`VaryRun`): the summary of the JSON, the verdict of each loop per row, the first rows, the
(Ms, phase margin) of every row for the robustness cloud, and the nominal drive and controller."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ._shared import _json_data
from .drive import VaryRun

SHOWN_ROWS = 30  # as many rows as `cdm vary`'s table shows


def loop_verdicts(row: dict[str, Any]) -> tuple[bool, bool, bool]:
    """(ideal loop met, as-built loop met, sampled loop met) of one row of `cdm vary`'s JSON, as the
    row's own verdict says: its `failed` lists each reason with the loop it belongs to (`ideal ...`,
    `as built ...`, `sampled ...`; without a sample time no reason is the sampled loop's), and a change
    that makes no drive (`no drive: ...`) fails every loop."""
    if row["met"]:
        return True, True, True
    reasons = row["failed"].split("; ")
    if any(r.startswith("no drive") for r in reasons):
        return False, False, False
    return (
        not any(r.startswith("ideal ") for r in reasons),
        not any(r.startswith("as built ") for r in reasons),
        not any(r.startswith("sampled ") for r in reasons),
    )


@dataclass(frozen=True)
class VaryReview:
    """A `cdm vary` run on a design spec, as its review page shows it.

    Attributes
    ----------
    meta, summary : dict
        The JSON's fields beside its rows, and its ``summary`` (worst cases, share met).
    all_met : bool
        The JSON's ``all_met``: False where the command exits 1.
    ideal_met, as_built_met : int
        Rows whose ideal loop, and whose loop as built, is stable, not degenerate and meets every
        requirement, the target and the torque limit (``summary["met"]`` counts the rows where every
        loop does).
    sampled_met : int or None
        With a sample time: rows whose sampled loop on the drive as built does; None without.
    rows : tuple of dict
        The first `SHOWN_ROWS` rows of the JSON.
    points : dict
        {"ideal": [(ms, pm)], "as_built": [(ms, pm)], "change": [...]}, one entry per row.
    failures : tuple of str
        The first failing rows, described as stderr gives them.
    form : str
        How the spec gives the plant: "physical", "measured" or "normalized".
    nominal : dict
        The nominal drive's fields as the spec gives them, the losses, and for a measured spec the
        derived Jl and Ks, by name.
    gains : dict
        The fixed controller's physical gains Kp, Ki, Kd, Td (15)-(18).
    """

    meta: dict[str, Any]
    summary: dict[str, Any]
    all_met: bool
    ideal_met: int
    as_built_met: int
    sampled_met: int | None
    rows: tuple[dict[str, Any], ...]
    points: dict[str, list[Any]]
    failures: tuple[str, ...]
    form: str
    nominal: dict[str, Any]
    gains: dict[str, float]


def vary_review(run: VaryRun) -> VaryReview:
    """Consume the rows of `run` (made with keep_points=True) once and gather its review."""
    ideal_met = as_built_met = sampled_met = 0
    shown: list[dict[str, Any]] = []
    for block in run.row_blocks():
        for row in block:
            ideal, as_built, sampled = loop_verdicts(row)
            ideal_met += ideal
            as_built_met += as_built
            sampled_met += sampled
        shown.extend(block[: max(0, SHOWN_ROWS - len(shown))])
    from ..core.drive.vary import DERIVED_FIELDS

    setup = run.setup
    g = setup.design.physical_gains
    nominal = setup.plan.nominal
    fields = dict(nominal.values)
    if nominal.form == "measured":
        fields.update({name: nominal.value(name) for name in DERIVED_FIELDS})
    return VaryReview(
        meta=run.meta(),
        summary=run.summary_dict(),
        all_met=run.all_met,
        ideal_met=ideal_met,
        as_built_met=as_built_met,
        sampled_met=sampled_met if run.setup.plan.sampled is not None else None,
        rows=tuple(shown),
        points=run.points,
        failures=tuple(run.first_failures),
        form=nominal.form,
        nominal=_json_data(fields),
        gains=_json_data({"Kp": g.Kp, "Ki": g.Ki, "Kd": g.Kd, "Td": g.Td}),
    )
