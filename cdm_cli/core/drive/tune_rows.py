"""Many speed controllers on one drive as built at once: the figures a search ranks them by.

`cdm tune` scans a few hundred m-IPD designs; checking each exactly on the drive
as built (core.drive.as_built_response.assess_actual: the argument principle on a dense grid
and a fixed-step simulation of the delay) costs some 60 ms a design. Here the
candidates are rows and every figure comes from array operations, in the
normalized units of as_built_response.normalize (t* = w_a t):

  * phase margins, delay margins and stability: exact, from the rational part of
    the loop (as_built_loop.delayed_margin_rows: the delay lowers the phase at each
    gain crossing by w T_m; the loop is stable exactly when the rational one is
    and T_m is below its delay margin). A rational loop that is unstable, or a
    delay at or beyond its delay margin, counts as unstable here, although a
    delay can in rare cases stabilize a loop: the search then passes it over;
  * without a delay, gain margin, Ms and Mt are core.numerics.margins' exact ones; with a
    delay they are the largest values on a grid of 2000 frequencies per row
    (geometric, 1e-2 to 1e3 of w_a, the peak polished by the parabola through its
    neighbours in log w; the gain margin from the phase crossings bracketed on the
    grid), so they can fall short of the exact maximum between grid points;
  * reference-step metrics: exact (core.response) without a delay; with one, of
    the closed loop whose delay is replaced by its [3/3] Pade approximant, whose
    phase error is below 2e-5 rad for w T_m <= 1.

What a search returns is then checked exactly (as_built_response.assess_drive), so no
number of these rows is ever reported as the figure of a design.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..numerics.arrays import Elementwise
from ..numerics.delayed import resolvable_rows
from ..numerics.margins import loop_margins_rows
from ..poly import polybatch as pb
from ..response import StepMetrics, step_metrics_rows
from .as_built import DrivePlant
from .as_built_loop import SpeedController, delayed_margin_rows
from .as_built_response import normalize

_PADE_ORDER = 3
_GRID_POINTS = 2000
_GRID = (1e-2, 1e3)  # in units of w_a


@dataclass(frozen=True)
class LoopRows:
    """Figures of one loop per row (times in the time unit of the model; NaN where unstable)."""

    stable: np.ndarray
    phase_margin_deg: np.ndarray
    gain_margin: np.ndarray  # inf: unbounded
    ms: np.ndarray
    mt: np.ndarray
    delay_margin_s: np.ndarray
    load_rise_time_s: np.ndarray
    load_overshoot_pct: np.ndarray
    load_settling_time_s: np.ndarray
    drive_rise_time_s: np.ndarray
    drive_overshoot_pct: np.ndarray
    drive_settling_time_s: np.ndarray
    resolvable: np.ndarray  # the exact check can resolve the delay's phase (numerics.delayed.resolvable_rows)

    def merged(self, other: LoopRows, order: np.ndarray) -> LoopRows:
        """The rows of self then other, reordered by order."""
        return LoopRows(
            *(np.concatenate((getattr(self, f), getattr(other, f)))[order] for f in LoopRows.__dataclass_fields__)
        )


def pade(delay: float, order: int = _PADE_ORDER) -> tuple[np.ndarray, np.ndarray]:
    """[n/n] Pade approximant of e^{-s T} (highest power first):
    c_k = (2n - k)! n! / ((2n)! k! (n - k)!), numerator sum c_k (-s T)^k, denominator sum c_k (s T)^k."""
    c = [
        math.factorial(2 * order - k)
        * math.factorial(order)
        / (math.factorial(2 * order) * math.factorial(k) * math.factorial(order - k))
        for k in range(order + 1)
    ]
    return (
        np.array([c[k] * (-delay) ** k for k in range(order, -1, -1)]),
        np.array([c[k] * delay**k for k in range(order, -1, -1)]),
    )


def _grid_peaks(
    numerator: np.ndarray, denominator: np.ndarray, delay: float, stable: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gain margin, Ms and Mt of L_r e^{-s T} on the grid of the module docstring, per row
    (numerator, denominator: rows of ascending coefficients)."""
    w = np.geomspace(*_GRID, _GRID_POINTS)
    s = np.broadcast_to(1j * w, (numerator.shape[0], w.size))
    loop = pb.polyval(s, numerator) / pb.polyval(s, denominator) * np.exp(-s * delay)
    sensitivity = np.abs(1.0 / (1.0 + loop))
    complementary = np.abs(loop / (1.0 + loop))
    # Phase crossings: Im L changes sign where Re L < 0; |L| interpolated linearly there.
    im = loop.imag
    change = (np.sign(im[:, :-1]) != np.sign(im[:, 1:])) & (loop.real[:, :-1] < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(change, im[:, :-1] / (im[:, :-1] - im[:, 1:]), np.nan)
        magnitude = np.abs(loop[:, :-1]) + share * (np.abs(loop[:, 1:]) - np.abs(loop[:, :-1]))
        gains = np.where(change & (magnitude < 1.0), 1.0 / magnitude, np.inf)
    gm = np.min(gains, axis=1)
    return (
        np.where(stable, gm, np.nan),
        np.where(stable, _polished_max(sensitivity, w), np.nan),
        np.where(stable, _polished_max(complementary, w), np.nan),
    )


def _polished_max(values: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Row maxima, each polished by the parabola through it and its neighbours in log w."""
    k = np.clip(np.argmax(values, axis=1), 1, w.size - 2)
    rows = np.arange(values.shape[0])
    y0, y1, y2 = values[rows, k - 1], values[rows, k], values[rows, k + 1]
    curvature = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.where(curvature < 0, 0.5 * (y0 - y2) / curvature, 0.0)
        polished = y1 - 0.25 * (y0 - y2) * offset
    maxima: np.ndarray = np.maximum(np.max(values, axis=1), np.where(np.isfinite(polished), polished, -np.inf))
    return maxima


def _ascending(p: np.ndarray, rows: int) -> np.ndarray:
    """A fixed polynomial (highest power first) as `rows` rows of ascending coefficients."""
    return np.broadcast_to(np.asarray(p, dtype=float)[::-1], (rows, np.size(p)))


def _step_rows(
    plant: DrivePlant,
    ctrl: SpeedController[Elementwise],
    numerator: np.ndarray,
    denominator: np.ndarray,
    rows: np.ndarray,
    delay: float,
) -> dict[str, list[StepMetrics | None]]:
    """Reference-step metrics of the load and the drive speed of the given rows (module docstring),
    {"load": [...], "drive": [...]} in the order of rows; numerator, denominator: of the loop, ascending."""
    p_num, p_den = pade(delay) if delay > 0 else (np.array([1.0]), np.array([1.0]))
    count = rows.size
    pade_den = _ascending(p_den, count)
    phi = pb.polyadd(pb.polymul(denominator[rows], pade_den), pb.polymul(numerator[rows], _ascending(p_num, count)))
    reference = np.column_stack(
        (
            np.broadcast_to(ctrl.ki, rows.size) if np.ndim(ctrl.ki) == 0 else np.asarray(ctrl.ki)[rows],
            np.broadcast_to(ctrl.kr, rows.size) if np.ndim(ctrl.kr) == 0 else np.asarray(ctrl.kr)[rows],
        )
    )
    high_first = phi[:, ::-1]
    nums, dens = [], []
    for key in ("load", "drive"):
        num = pb.polymul(pb.polymul(reference, _ascending(plant.torque_numerators()[key], count)), pade_den)[:, ::-1]
        nums += list(num)
        dens += list(high_first)
    metrics = step_metrics_rows(nums, dens) if count else []
    return {"load": metrics[:count], "drive": metrics[count:]}


def tune_rows(
    drive: DrivePlant, controllers: SpeedController[Elementwise], needed: np.ndarray | None = None
) -> LoopRows:
    """The figures of the controllers on the drive as built (module docstring), times in the drive's unit
    (s, or normalized time for the model (13)).

    controllers: one SpeedController whose gains are arrays, one entry per row (physical units).
    needed: the rows whose step metrics are wanted (default all stable ones); the others get NaN.
    """
    plant, ctrl, scales = normalize(drive, controllers)
    count = np.size(controllers.ki)
    gains = {
        name: np.broadcast_to(np.asarray(getattr(ctrl, name), dtype=float), (count,))
        for name in ("ki", "kp", "kd", "Td", "kr")
    }
    ctrl = SpeedController(**gains)
    # L_r = b_y N_d / (s (Td s + 1) D (T s + 1)), as rows of ascending coefficients.
    feedback = np.column_stack((gains["ki"], gains["kp"], gains["kd"]))
    numerator = pb.polymul(feedback, _ascending(plant.torque_numerators()["drive"], count))
    filtered = np.column_stack((np.zeros(count), np.ones(count), gains["Td"]))
    denominator = pb.polymul(
        pb.polymul(filtered, _ascending(plant.denominator(), count)), _ascending(plant.torque_lag(), count)
    )
    delay = plant.delay_s
    if delay == 0:
        exact = loop_margins_rows(numerator[:, ::-1], denominator[:, ::-1], with_poles=False)
        stable, pm, dm = exact.stable, exact.phase_margin_deg, exact.delay_margin
        gm, ms, mt = exact.gain_margin, exact.ms, exact.mt
    else:
        delayed = delayed_margin_rows(numerator[:, ::-1], denominator[:, ::-1], np.full(count, delay))
        stable, pm, dm = delayed.stable, delayed.phase_margin_deg, delayed.delay_margin
        gm, ms, mt = _grid_peaks(numerator, denominator, delay, stable)
    wanted = np.nonzero(stable if needed is None else (stable & needed))[0]
    metrics = _step_rows(plant, ctrl, numerator, denominator, wanted, delay)
    figures = {
        f"{output}_{name}": np.full(count, np.nan)
        for output in ("load", "drive")
        for name in ("rise_time_s", "overshoot_pct", "settling_time_s")
    }
    for output in ("load", "drive"):
        for k, m in zip(wanted, metrics[output]):
            if m is not None:
                figures[f"{output}_rise_time_s"][k] = m.rise_time_s / scales.omega_a
                figures[f"{output}_overshoot_pct"][k] = m.overshoot_pct
                figures[f"{output}_settling_time_s"][k] = m.settling_time_s / scales.omega_a
    return LoopRows(
        stable=np.asarray(stable, bool),
        phase_margin_deg=np.where(stable, pm, np.nan),
        gain_margin=gm,
        ms=ms,
        mt=mt,
        delay_margin_s=dm / scales.omega_a,
        **figures,
        resolvable=resolvable_rows(
            _largest_pole(plant, gains["Td"]), delay, numerator.shape[1] + denominator.shape[1] - 2
        ),
    )


def _largest_pole(plant: DrivePlant, Td: np.ndarray) -> np.ndarray:
    """The largest |pole| of each row's L_r: those of D(s), of the lag 1/(T s + 1) and of the filter 1/(Td s + 1)."""
    mechanics = float(np.max(np.abs(np.roots(plant.denominator()))))
    lag = 1.0 / plant.torque_lag_s if plant.torque_lag_s > 0 else 0.0
    with np.errstate(divide="ignore"):
        derivative = np.where(Td > 0, 1.0 / Td, 0.0)
    return np.maximum(derivative, max(mechanics, lag))
