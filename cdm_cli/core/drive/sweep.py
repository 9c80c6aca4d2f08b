"""The nominal m-IPD design over a family of plants, vectorized (Figs. 8, 11, 12, 14).

Every step of `design_mipd` and `assess_design` runs on arrays here: the closed
forms (29)-(32) elementwise, the margins on stacks of loops, and the step
metrics by time scaling. With the ratios fixed, the load response
K_i*/P(s) = 1/P_1(tau s) is the unit-tau response f stretched by tau (Theorem 4
of paper 001), so its metrics are those of f times tau. The drive response is
(s^2 + 1) times the load response; in the scaled time u = t/tau it is
    y_drive(u) = f(u) + f''(u) / tau^2,
a one-parameter family on one shared grid (`family_step_metrics`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, replace

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.arrays import Elementwise
from ..numerics.margins import MarginRows, loop_margins_rows
from ..poly.ratios import coefficients_from_ratios
from ..response import StepResponse, family_peaks, family_step_metrics
from ..response.scalar import StepMetricRows
from .twomass import (
    NEGLIGIBLE_LOAD,
    MipdGains,
    TwoMassPlant,
    admissible,
    assignment_error,
    characteristic_coefficients_rows,
    check_assignment,
    closed_loop_rows,
    gains_from_coefficients,
    loop_polynomial_rows,
    physical_gains,
    q_lower_bound,
    rounding_condition,
    tau_limits,
    tau_roots_unchecked,
)

Progress = Callable[[int, int], None]
CHUNK = 1_000  # rows per thread task: a sweep of 2,000 points already uses both cores
BLOCK = 50_000  # points per block of a streamed sweep (sweep_blocks); a multiple of CHUNK, so that
# the chunks, whose drive metrics share one grid, and hence the rows are those of one sweep_mipd


@dataclass(frozen=True)
class SweepResult:
    """One entry per plant; NaN (and stable = False) where the design is infeasible.

    Times are normalized (t* = w_a t); divide by plants.omega_a for seconds.
    Frequencies are not reported per row.
    """

    plants: TwoMassPlant[Elementwise]  # fields are arrays, or some held as floats
    gamma: tuple[float, ...]
    q_bound: float
    tau_min: float
    tau_max: float
    feasible: np.ndarray
    tau1: np.ndarray
    tau2: np.ndarray
    tau: np.ndarray  # the root used, tau2 where admissible, else tau1
    chosen: np.ndarray  # 2, 1, or 0 for none
    gains: MipdGains[Elementwise]  # normalized, arrays
    physical_gains: MipdGains[Elementwise]  # arrays
    phase_margin_deg: np.ndarray
    gain_margin: np.ndarray
    ms: np.ndarray
    mt: np.ndarray
    stable: np.ndarray
    load_rise_time: np.ndarray
    load_settling_time: np.ndarray
    load_overshoot_pct: np.ndarray
    drive_rise_time: np.ndarray
    drive_settling_time: np.ndarray
    drive_overshoot_pct: np.ndarray

    @property
    def q_values(self) -> np.ndarray:
        return _family_q(self.plants)

    @property
    def degenerate(self) -> np.ndarray:
        """Per row: stable, but |phase margin| under 1 deg or Ms or Mt over 100 (assessment.is_degenerate)."""
        from .assessment import degenerate_rows

        degenerate: np.ndarray = degenerate_rows(self.phase_margin_deg, self.ms, self.mt, self.stable)
        return degenerate


def _family_q(plants: TwoMassPlant[Elementwise]) -> np.ndarray:
    """q per member of the family; a Ks sweep leaves q constant, so broadcast it to the family."""
    shape = np.broadcast(np.asarray(plants.Jm), np.asarray(plants.Jl), np.asarray(plants.Ks)).shape
    return np.array(np.broadcast_to(np.asarray(plants.q, dtype=float), shape or (1,)), dtype=float)


def _feasibility(
    plants: TwoMassPlant[Elementwise], gamma: tuple[float, ...]
) -> tuple[np.ndarray, float, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """q, tau_min, tau_max, tau1, tau2, the root chosen and feasibility per member (closed forms)."""
    q = _family_q(plants)
    try:
        tau_min, tau_max = tau_limits(gamma)
    except InfeasibleDesign:
        tau_min = tau_max = float("nan")
    tau1, tau2 = tau_roots_unchecked(q, gamma)
    ok2, ok1 = admissible(tau2, tau_min, tau_max), admissible(tau1, tau_min, tau_max)
    chosen = np.where(ok2, 2, np.where(ok1, 1, 0))
    feasible = (chosen > 0) & (1.0 - q > NEGLIGIBLE_LOAD)  # as require_two_masses
    # As families.check_numeric_range: plants whose w_a or w_r leave floating point have no design.
    with np.errstate(all="ignore"):
        for frequency in (plants.omega_a, plants.omega_r):
            value = np.broadcast_to(np.asarray(frequency, dtype=float), q.shape)
            feasible &= np.isfinite(value) & (value >= np.finfo(float).tiny)
    return q, tau_min, tau_max, tau1, tau2, chosen, feasible


def any_feasible(plants: TwoMassPlant[Elementwise], gamma: Sequence[float]) -> bool:
    """Whether some member of the family has a design (the closed forms only, no checks)."""
    return bool(_feasibility(plants, tuple(float(g) for g in gamma))[-1].any())


def _part(plants: TwoMassPlant[Elementwise], size: int, part: slice) -> TwoMassPlant[Elementwise]:
    """The members `part` of a family of `size` plants."""

    def cut(field: Elementwise) -> np.ndarray:
        value = np.asarray(field)
        members: np.ndarray = np.broadcast_to(value, (size,))[part].copy() if value.ndim else value
        return members

    return replace(plants, Jm=cut(plants.Jm), Jl=cut(plants.Jl), Ks=cut(plants.Ks))


def sweep_blocks(
    plants: TwoMassPlant[Elementwise], gamma: Sequence[float], progress: Progress | None = None, block: int = BLOCK
) -> Iterator[SweepResult]:
    """sweep_mipd of the family, one block of `block` consecutive members at a time: the
    rows are the same, and a consumer that writes each block out and drops it keeps the
    memory of one block, whatever the length of the sweep."""
    size = _family_q(plants).size
    for start in range(0, size, block):
        part = slice(start, min(start + block, size))

        def step(done: int, total: int, offset: int = start) -> None:
            if progress:
                progress(offset + done, size)

        yield sweep_mipd(_part(plants, size, part), gamma, step)


_COLUMNS = (
    "pm",
    "gm",
    "ms",
    "mt",
    "load_rise",
    "load_settle",
    "load_over",
    "drive_rise",
    "drive_settle",
    "drive_over",
    "Kp",
    "Ki",
    "Kd",
    "Td",
)


def _check_rows(
    q: np.ndarray,
    tau: np.ndarray,
    gamma: tuple[float, ...],
    index: np.ndarray,
    columns: dict[str, np.ndarray],
    stable: np.ndarray,
    progress: Progress | None,
) -> None:
    """Fill `columns` and `stable` at the feasible rows `index`: the gains (26), the assignment checked,
    the margins of (35) and the step metrics, scaled by tau from the unit-tau response."""
    size = q.size
    coefficients = characteristic_coefficients_rows(q[index], tau[index], gamma)
    gains = gains_from_coefficients(coefficients, q[index])
    numerator, denominator = loop_polynomial_rows(q[index], gains)
    closed = closed_loop_rows(q[index], gains)
    absolute = MipdGains(*(np.abs(getattr(gains, name)) for name in ("Kp", "Ki", "Kd", "Td")))
    magnitude = closed_loop_rows(q[index], absolute)
    check_assignment(assignment_error(closed, gamma, tau[index]), rounding_condition(closed, magnitude), "a q sweep")
    for name in ("Kp", "Ki", "Kd", "Td"):
        columns[name][index] = getattr(gains, name)

    unit = StepResponse([1.0], coefficients_from_ratios(gamma, 1.0, 1.0))
    load = family_step_metrics(unit, [0.0])

    def checks(part: slice) -> tuple[slice, MarginRows, StepMetricRows]:
        return (
            part,
            loop_margins_rows(numerator[part], denominator[part], with_poles=False),
            family_step_metrics(unit, 1.0 / tau[index[part]] ** 2),
        )

    # LAPACK and large array operations release the GIL: two threads use both cores.
    # Chunks by the position in the family (rows k CHUNK .. (k + 1) CHUNK - 1, the feasible ones),
    # so that a block of sweep_blocks, a whole number of chunks, gets the same chunks.
    bounds = np.searchsorted(index, np.arange(0, size + CHUNK, CHUNK))
    parts = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    done = 0
    pool = ThreadPoolExecutor(max_workers=min(2, os.cpu_count() or 1))
    try:
        futures = [pool.submit(checks, part) for part in parts]
        for future in as_completed(futures):
            part, margins, drive = future.result()
            rows = index[part]
            columns["pm"][rows] = margins.phase_margin_deg
            columns["gm"][rows] = margins.gain_margin
            columns["ms"][rows] = margins.ms
            columns["mt"][rows] = margins.mt
            stable[rows] = margins.stable
            scale = tau[rows]
            columns["load_rise"][rows] = load.rise_time[0] * scale
            columns["load_settle"][rows] = load.settling_time[0] * scale
            columns["load_over"][rows] = load.overshoot_pct[0]
            columns["drive_rise"][rows] = drive.rise_time * scale
            columns["drive_settle"][rows] = drive.settling_time * scale
            columns["drive_over"][rows] = drive.overshoot_pct
            done += rows.size
            if progress:
                progress(done, index.size)
    except BaseException:
        # An ending signal (raised here by its handler) or an error: the queued chunks are dropped, not
        # computed, so that the command ends at once; leaving a `with` block would wait for all of them.
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


def sweep_mipd(
    plants: TwoMassPlant[Elementwise], gamma: Sequence[float], progress: Progress | None = None
) -> SweepResult:
    """The nominal m-IPD design and its checks for every plant of the family."""
    gamma = tuple(float(g) for g in gamma)
    q, tau_min, tau_max, tau1, tau2, chosen, feasible = _feasibility(plants, gamma)
    size = q.size
    tau = np.where(chosen == 2, tau2, np.where(chosen == 1, tau1, np.nan))

    columns = {name: np.full(size, np.nan) for name in _COLUMNS}
    stable = np.zeros(size, dtype=bool)
    index = np.nonzero(feasible)[0]
    if index.size:
        _check_rows(q, tau, gamma, index, columns, stable, progress)
    normalized: MipdGains[Elementwise] = MipdGains(columns["Kp"], columns["Ki"], columns["Kd"], columns["Td"])
    unstable = ~stable
    for name in ("load_rise", "load_settle", "load_over", "drive_rise", "drive_settle", "drive_over"):
        columns[name][unstable] = np.nan
    return SweepResult(
        plants=plants,
        gamma=gamma,
        q_bound=q_lower_bound(gamma),
        tau_min=tau_min,
        tau_max=tau_max,
        feasible=feasible,
        tau1=tau1,
        tau2=tau2,
        tau=tau,
        chosen=chosen,
        gains=normalized,
        physical_gains=physical_gains(normalized, plants),
        phase_margin_deg=columns["pm"],
        gain_margin=columns["gm"],
        ms=columns["ms"],
        mt=columns["mt"],
        stable=stable,
        load_rise_time=columns["load_rise"],
        load_settling_time=columns["load_settle"],
        load_overshoot_pct=columns["load_over"],
        drive_rise_time=columns["drive_rise"],
        drive_settling_time=columns["drive_settle"],
        drive_overshoot_pct=columns["drive_over"],
    )


def load_step_peaks(result: SweepResult) -> np.ndarray:
    """max |w_l(t)| after a unit load-torque step, per plant of the sweep, normalized (13);
    NaN where there is no stable design.

    In normalized units the loop gives w_l / T_L = -s M(s) / ((1 - q) P(s)) with
        M(s) = q Td s^3 + (q + Kd) s^2 + ((1 - q) Td + Kp) s + 1 - q + Ki,
    so a unit step of T_L gives W_l(s) = -M(s) / ((1 - q) P(s)); the design makes
    P(s) = a_0 P_1(tau s), P_1 the unit polynomial of the ratios (A.8) and a_0 = Ki. In the
    scaled time u = t/tau (Theorem 4 of paper 001 once more)
        w_l(u) = sum_k c_k f^(k+1)(u),  c_k = -m_k tau^-(k+1) / ((1 - q) a_0),
    m_k the coefficient of s^k in M and f the step response of 1/P_1: a family of four
    weights on one grid (`family_peaks`).
    """
    peaks = np.full(result.tau.shape, np.nan)
    rows = np.nonzero(result.feasible & result.stable)[0]
    if rows.size == 0:
        return peaks
    q, tau = result.q_values[rows], result.tau[rows]
    Kp, Ki, Kd, Td = (getattr(result.gains, name)[rows] for name in ("Kp", "Ki", "Kd", "Td"))
    m = np.stack([1.0 - q + Ki, (1.0 - q) * Td + Kp, q + Kd, q * Td], axis=1)  # m_0 .. m_3
    weights = -m * tau[:, None] ** -np.arange(1.0, 5.0) / ((1.0 - q) * Ki)[:, None]
    unit = StepResponse([1.0], coefficients_from_ratios(result.gamma, 1.0, 1.0))
    peaks[rows] = family_peaks(unit, weights, range(1, 5))[0]
    return peaks
