"""A spec's target and requirements checked on every row of a sweep, as `cdm design` checks them.

Each row of a sweep (core.drive.sweep.SweepResult) is the nominal design of its plant. Its ideal
loop is judged as core.drive.assessment.assess_design judges a design: the target (the rise time
of the target's output) and every requirement (overshoot and settling of that output, margins
of a stable loop), stable and not degenerate (assessment.loop_met), by the same rules on arrays
(assessment.requirement_rows, rise_time_met). On a drive as built (damping, friction, torque
lag or delay) each row's design is also judged on its plant as built, as
core.drive.as_built_response.assess_drive does (the requirements, a stable loop), row by row on
the figures of core.drive.as_built_rows. A row without a design (below the bound of (34)) meets
nothing. SweepVerdict sums the checks up: which rows meet the spec, why the others miss it, and
where they lie in the sweep.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .as_built_response import DriveAssessment
from .assessment import Output, Requirements, Target, loop_met, loop_requirement_checks, requirement_rows, rise_time_met

if TYPE_CHECKING:
    from .as_built_rows import AsBuiltRow
    from .sweep import SweepResult

TARGET_CHECK = "target_rise_time_s"  # the name of the target's check among the requirements'


@dataclass(frozen=True)
class SweepChecks:
    """The checks of every row of a sweep (arrays of one entry per row).

    names: the stated checks in report order (TARGET_CHECK first where the spec has a target; the
    target is the design's, judged on the ideal loop as `cdm design` does); ideal, as_built: for
    each name (as_built: each requirement) whether the row meets it; ideal_met: the ideal loop
    stable, not degenerate, the target and every requirement met; as_built_met: the loop as
    built stable and every requirement met (None without a drive as built); met: both.
    """

    output: Output
    names: tuple[str, ...]
    ideal: dict[str, np.ndarray]
    as_built: dict[str, np.ndarray] | None
    ideal_met: np.ndarray
    as_built_met: np.ndarray | None

    @property
    def met(self) -> np.ndarray:
        """Per row: the ideal loop and, on a drive as built, the loop as built meet the spec."""
        met: np.ndarray = self.ideal_met if self.as_built_met is None else self.ideal_met & self.as_built_met
        return met


def _ideal_checks(
    result: SweepResult, target: Target | None, requirements: Requirements, output: Output
) -> dict[str, np.ndarray]:
    """{check: met per row} of the ideal loops, in the plant's time unit (s, or normalized for (13))."""
    omega_a = np.broadcast_to(np.asarray(result.plants.omega_a, dtype=float), result.q_values.shape)
    stable = result.stable
    missing = np.full(stable.shape, np.nan)

    def margin(values: np.ndarray) -> np.ndarray:  # an unstable loop has no margins (loop_requirement_checks)
        kept: np.ndarray = np.where(stable, values, missing)
        return kept

    times = {
        "rise": getattr(result, f"{output}_rise_time") / omega_a,
        "settling": getattr(result, f"{output}_settling_time") / omega_a,
    }
    checks: dict[str, np.ndarray] = {}
    if target is not None:
        checks[TARGET_CHECK] = np.asarray(rise_time_met(target, times["rise"]), dtype=bool)
    rows = requirement_rows(
        requirements,
        getattr(result, f"{output}_overshoot_pct"),
        times["settling"],
        margin(result.phase_margin_deg),
        margin(result.gain_margin),
        margin(result.ms),
        margin(result.mt),
    )
    for name, _, _, met in rows:
        checks[name] = np.asarray(met, dtype=bool)
    return checks


def _as_built_checks(
    size: int, rows: Mapping[int, AsBuiltRow], requirements: Requirements, output: Output
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """({requirement: met per row}, met per row) of the designs on their plants as built
    (rows: {index: core.drive.as_built_rows.AsBuiltRow}, the feasible rows), as assess_drive checks them."""
    names = [name for name, _, _, _ in requirement_rows(requirements, *(None,) * 6)]
    checks = {name: np.zeros(size, dtype=bool) for name in names}
    met = np.zeros(size, dtype=bool)
    for k, row in rows.items():
        actual = row.actual
        found = tuple(loop_requirement_checks(requirements, getattr(actual, output), actual.margins))
        for check in found:
            checks[check.name][k] = check.met
        met[k] = DriveAssessment(actual.plant, actual, None, 0.0, True, found).all_met
    return checks, met


def sweep_checks(
    result: SweepResult,
    target: Target | None,
    requirements: Requirements,
    as_built: Mapping[int, AsBuiltRow] | None = None,
) -> SweepChecks:
    """The target and the requirements on every row of the sweep, ideal and (with `as_built`, the
    rows of core.drive.as_built_rows by index) on the drive as built (module docstring)."""
    output: Output = target.output if target else "load"
    ideal = _ideal_checks(result, target, requirements, output)
    target_met = ideal.get(TARGET_CHECK, True)
    every = np.logical_and.reduce([ideal[n] for n in ideal if n != TARGET_CHECK], initial=True)
    ideal_met = np.asarray(loop_met(result.stable, result.degenerate, target_met, every), dtype=bool)
    checks, as_built_met = None, None
    if as_built is not None:
        checks, as_built_met = _as_built_checks(result.q_values.size, as_built, requirements, output)
    return SweepChecks(output, tuple(ideal), ideal, checks, ideal_met, as_built_met)


@dataclass(frozen=True)
class RowRange:
    """Consecutive rows first..last (indices from 0, both included) and the swept values there."""

    first: int
    last: int
    low: float  # the swept value (q, or the spec's field) at row first
    high: float  # and at row last

    @property
    def count(self) -> int:
        return self.last - self.first + 1


@dataclass(frozen=True)
class SweepVerdict:
    """Which rows of a sweep meet the spec, decided from its SweepChecks.

    A row meets the spec when it has a design whose ideal loop is stable, not degenerate and meets
    the target and every requirement, and whose loop on the drive as built (where the spec has
    one) is stable and meets every requirement: as `cdm design` judges that design. A row without
    a design (below the bound of (34)) misses the spec when the spec states a target or a
    requirement; with none stated it is a row of the map, as in a sweep without a spec.

    Attributes
    ----------
    rows, met : int
        The rows, and those that meet the spec.
    infeasible : int
        Rows without a design.
    unstable, unstable_as_built, degenerate : int
        Rows with a design whose ideal loop, or loop as built (None without a drive as built), is
        unstable; whose ideal loop is degenerate.
    failed : tuple of (str, int)
        Per check column (``ideal_<check>_met``, ``as_built_<check>_met``): the rows with a design
        that miss it.
    missed : tuple of RowRange
        Every row that misses the spec, as runs of consecutive rows.
    stated : bool
        The spec states a target or a requirement.
    """

    rows: int
    met: int
    infeasible: int
    unstable: int
    unstable_as_built: int | None
    degenerate: int
    failed: tuple[tuple[str, int], ...]
    missed: tuple[RowRange, ...]
    stated: bool

    @property
    def missed_count(self) -> int:
        return sum(r.count for r in self.missed)

    @property
    def share_met(self) -> float:
        """The share of the rows that meet the spec, 0 to 1."""
        return self.met / self.rows if self.rows else 0.0

    @property
    def all_met(self) -> bool:
        return not self.missed

    def then(self, later: SweepVerdict) -> SweepVerdict:
        """The verdict of this block of rows followed by the `later` one (its indices already of the whole sweep)."""
        missed = list(self.missed)
        for run in later.missed:
            if missed and missed[-1].last + 1 == run.first:
                missed[-1] = RowRange(missed[-1].first, run.last, missed[-1].low, run.high)
            else:
                missed.append(run)
        failed = dict(self.failed)
        for name, count in later.failed:
            failed[name] = failed.get(name, 0) + count
        as_built = (self.unstable_as_built, later.unstable_as_built)
        return SweepVerdict(
            self.rows + later.rows,
            self.met + later.met,
            self.infeasible + later.infeasible,
            self.unstable + later.unstable,
            None if None in as_built else sum(a or 0 for a in as_built),
            self.degenerate + later.degenerate,
            tuple(failed.items()),
            tuple(missed),
            self.stated,
        )


def _runs(rows: np.ndarray, values: np.ndarray, offset: int) -> tuple[RowRange, ...]:
    """The rows (sorted indices within a block) as runs of consecutive rows, indexed from offset."""
    if rows.size == 0:
        return ()
    breaks = np.nonzero(np.diff(rows) > 1)[0]
    starts, ends = np.append(rows[0], rows[breaks + 1]), np.append(rows[breaks], rows[-1])
    return tuple(
        RowRange(int(a) + offset, int(b) + offset, float(values[a]), float(values[b]))
        for a, b in zip(starts.tolist(), ends.tolist())
    )


def sweep_verdict(
    result: SweepResult,
    checks: SweepChecks,
    x: np.ndarray,
    stated: bool,
    as_built: dict[int, AsBuiltRow] | None,
    offset: int,
) -> SweepVerdict:
    """The SweepVerdict of a sweep (or of one block of it, starting at row `offset`); x: the swept values."""
    feasible, met = result.feasible, checks.met
    missed = ~met & (feasible | stated)
    failed = [(f"ideal_{n}_met", int(np.count_nonzero(feasible & ~m))) for n, m in checks.ideal.items()]
    failed += [(f"as_built_{n}_met", int(np.count_nonzero(feasible & ~m))) for n, m in (checks.as_built or {}).items()]
    return SweepVerdict(
        rows=int(feasible.size),
        met=int(np.count_nonzero(met)),
        infeasible=int(np.count_nonzero(~feasible)),
        unstable=int(np.count_nonzero(feasible & ~result.stable)),
        unstable_as_built=None if as_built is None else sum(not r.actual.margins.stable for r in as_built.values()),
        degenerate=int(np.count_nonzero(result.degenerate)),
        failed=tuple(failed),
        missed=_runs(np.nonzero(missed)[0], x, offset),
        stated=stated,
    )
