"""The designed controller on the drive as built: the loop with damping, torque lag and delay.

The speed controllers here all have the two-degree-of-freedom form
    u = [ki (r - y)/s + kr r - (kp + kd s) y] / (Td s + 1),
which is paper 000's m-IPD (kr = 0), its I-PD (Td = 0) and IP (kd = Td = 0),
and the bandwidth-tuned PI (kd = Td = 0, kr = kt). As polynomials,
    a(s) = s (Td s + 1),  b_r(s) = kr s + ki,  b_y(s) = kd s^2 + kp s + ki.
The plant is core.drive.as_built.DrivePlant: motor speed N_d(s) / (D(s) (T s + 1)) per
torque command, with the measurement e^{-s T_m}. The loop is
    L(s) = L_r(s) e^{-s T_m},   L_r = b_y N_d / (a D (T s + 1)),
and the closed-loop characteristic function is the quasi-polynomial
    Q(s) = a D (T s + 1) + b_y N_d e^{-s T_m}.

Margins with the exact delay (`delayed_margins`) are those of any loop N/D e^{-sT}, computed by
core.numerics.delayed (its module docstring gives the method: exact |L| = 1 crossings, a refined
phase grid for the phase crossings, Ms and Mt, and the argument principle for stability). Here
only the drive's cause of a refused biproper loop is added.
With T_m = 0 the loop is rational and `delayed_margins` is core.numerics.margins.loop_margins.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Generic

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.arrays import OneOrFamily
from ..numerics.delayed import delayed_margins as generic_delayed_margins
from ..numerics.delayed import trim as _trim
from ..numerics.margins import Margins, delay_margin_rows, loop_margins_rows

if TYPE_CHECKING:
    from .twomass import MipdGains
from .as_built import DrivePlant


@dataclass(frozen=True)
class SpeedController(Generic[OneOrFamily]):
    """u = [ki (r - y)/s + kr r - (kp + kd s) y] / (Td s + 1), physical units (module docstring).

    `SpeedController[Elementwise]` holds arrays of gains, one controller per row."""

    ki: OneOrFamily
    kp: OneOrFamily
    kd: OneOrFamily = 0.0
    Td: OneOrFamily = 0.0
    kr: OneOrFamily = 0.0

    @classmethod
    def from_gains(cls, gains: MipdGains) -> SpeedController:
        """Paper 000's m-IPD (and I-PD, IP) from its physical gains (15)-(18)."""
        return SpeedController(ki=float(gains.Ki), kp=float(gains.Kp), kd=float(gains.Kd), Td=float(gains.Td))

    def denominator(self) -> np.ndarray:
        return np.array([self.Td, 1.0, 0.0]) if self.Td > 0 else np.array([1.0, 0.0])

    def reference_numerator(self) -> np.ndarray:
        return np.array([self.kr, self.ki])

    def feedback_numerator(self) -> np.ndarray:
        return np.array([self.kd, self.kp, self.ki])


def _float_row(a: Sequence[float] | np.ndarray) -> np.ndarray:
    """a as a 1-D float array (itself when it is one already: a vary builds thousands of loops)."""
    if isinstance(a, np.ndarray) and a.ndim == 1 and a.dtype == np.float64:
        return a
    return np.atleast_1d(np.asarray(a, dtype=float))


def _mul(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> np.ndarray:
    """The product of two polynomials, highest power first: np.polymul's values without its poly1d
    objects, which cost more than the product when a vary builds thousands of loops."""
    return np.convolve(_float_row(a), _float_row(b))


def _padded(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """a and b zero-padded in front to one length, as np.polyadd and np.polysub pad them."""
    if a.size < b.size:
        a = np.concatenate((np.zeros(b.size - a.size), a))
    elif b.size < a.size:
        b = np.concatenate((np.zeros(a.size - b.size), b))
    return a, b


def _lead_trimmed(p: np.ndarray) -> np.ndarray:
    """numerics.delayed.trim of a 1-D float row (p from its first non-zero coefficient on, [0.] for
    the zero polynomial), by a scan of the few coefficients rather than np.flatnonzero."""
    for k, value in enumerate(p.tolist()):
        if value != 0:
            return p[k:]
    return np.array([0.0])


def loop_polynomials(plant: DrivePlant, controller: SpeedController) -> tuple[np.ndarray, np.ndarray]:
    """(N_r, D_r) of the rational part of the loop, highest power first: L = N_r/D_r e^{-s T_m}."""
    numerator = _mul(controller.feedback_numerator(), plant.torque_numerators()["drive"])
    denominator = _mul(_mul(controller.denominator(), plant.denominator()), plant.torque_lag())
    return _lead_trimmed(numerator), _lead_trimmed(denominator)


@dataclass(frozen=True)
class ClosedLoop:
    """The delay-free closed loop as transfer functions over one characteristic polynomial."""

    characteristic: np.ndarray  # a D (T s + 1) + b_y N_d
    reference: dict[str, np.ndarray]  # {"load", "drive"}: numerators of r -> speed
    load_torque: dict[str, np.ndarray]  # {"load", "drive"}: numerators of T_L -> speed


def closed_loop(
    plant: DrivePlant, controller: SpeedController, loop: tuple[np.ndarray, np.ndarray] | None = None
) -> ClosedLoop:
    """Transfer functions of the loop without delay (the plant's delay is not read); loop: its
    loop_polynomials, where the caller has them already.

    With u = (b_r r - b_y w_m)/a and the plant of core.drive.as_built,
        w_x / r   = b_r N_x / Phi,                   Phi = a D lag + b_y N_d,
        w_m / T_L = M_d a lag / Phi,
        w_l / T_L = (M_l a lag - s b_y) / Phi,
    the last by the identity M_l N_d - N_l M_d = -s D(s) of the damped two-mass mechanics.
    """
    numerator, denominator = loop if loop is not None else loop_polynomials(plant, controller)
    phi = _lead_trimmed(np.add(*_padded(_float_row(denominator), _float_row(numerator))))
    torque = plant.torque_numerators()
    load = plant.load_torque_numerators()
    a_lag = _mul(controller.denominator(), plant.torque_lag())
    reference = {k: _lead_trimmed(_mul(controller.reference_numerator(), torque[k])) for k in ("load", "drive")}
    disturbance = {
        "drive": _lead_trimmed(_mul(load["drive"], a_lag)),
        "load": _lead_trimmed(
            np.subtract(*_padded(_mul(load["load"], a_lag), _mul([1.0, 0.0], controller.feedback_numerator())))
        ),
    }
    return ClosedLoop(phi, reference, disturbance)


def _mul_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`_mul` of every row of a with the same row of b (rows of one width each, highest power first)."""
    out = np.zeros((a.shape[0], a.shape[1] + b.shape[1] - 1))
    for j in range(b.shape[1]):
        out[:, j : j + a.shape[1]] += a * b[:, j : j + 1]
    return out


def _padded_rows(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`_padded` of rows: zeros in front of the narrower stack."""
    width = max(a.shape[1], b.shape[1])
    return (np.pad(a, ((0, 0), (width - a.shape[1], 0))), np.pad(b, ((0, 0), (width - b.shape[1], 0))))


def closed_loops_rows(
    plants: Sequence[DrivePlant], controllers: Sequence[SpeedController]
) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[ClosedLoop]]:
    """loop_polynomials and closed_loop of every (plant, controller) pair, the products taken on the
    rows of all pairs alike (the same lag and filter) at once: the same polynomials to rounding."""
    loops: list[tuple[np.ndarray, np.ndarray]] = [(np.zeros(0), np.zeros(0))] * len(plants)
    closed: list[ClosedLoop | None] = [None] * len(plants)
    groups: dict[tuple[bool, bool], list[int]] = {}
    for k, (p, c) in enumerate(zip(plants, controllers)):
        groups.setdefault((p.torque_lag_s > 0, c.Td > 0), []).append(k)
    for members in groups.values():

        def stack(f: Callable[[DrivePlant, SpeedController], np.ndarray]) -> np.ndarray:
            return np.array([f(plants[k], controllers[k]) for k in members], dtype=float)  # noqa: B023

        feedback = stack(lambda p, c: c.feedback_numerator())
        torque = {key: stack(lambda p, c: p.torque_numerators()[key]) for key in ("load", "drive")}  # noqa: B023
        load = {key: stack(lambda p, c: p.load_torque_numerators()[key]) for key in ("load", "drive")}  # noqa: B023
        a_lag = _mul_rows(stack(lambda p, c: c.denominator()), stack(lambda p, c: p.torque_lag()))
        numerator = _mul_rows(feedback, torque["drive"])
        denominator = _mul_rows(
            _mul_rows(stack(lambda p, c: c.denominator()), stack(lambda p, c: p.denominator())),
            stack(lambda p, c: p.torque_lag()),
        )
        phi = np.add(*_padded_rows(denominator, numerator))
        reference = {
            key: _mul_rows(stack(lambda p, c: c.reference_numerator()), torque[key]) for key in ("load", "drive")
        }
        derivative = np.tile([1.0, 0.0], (len(members), 1))
        disturbance = {
            "drive": _mul_rows(load["drive"], a_lag),
            "load": np.subtract(*_padded_rows(_mul_rows(load["load"], a_lag), _mul_rows(derivative, feedback))),
        }
        for j, k in enumerate(members):
            loops[k] = (_lead_trimmed(numerator[j]), _lead_trimmed(denominator[j]))
            closed[k] = ClosedLoop(
                _lead_trimmed(phi[j]),
                {key: _lead_trimmed(value[j]) for key, value in reference.items()},
                {key: _lead_trimmed(value[j]) for key, value in disturbance.items()},
            )
    return loops, [c for c in closed if c is not None]


# -- margins with the exact delay ------------------------------------------------------
def delayed_margins(
    numerator: Sequence[float] | np.ndarray,
    denominator: Sequence[float] | np.ndarray,
    delay: float,
    force_grid: bool = False,
) -> Margins:
    """numerics.delayed.delayed_margins of the drive's loop, with the cause of a biproper loop named."""
    if (delay != 0.0 or force_grid) and _trim(numerator).size >= _trim(denominator).size:
        raise InfeasibleDesign(
            "the loop is biproper (an I-PD derivative of the measured speed with no torque lag), so with the "
            "measurement delay it is of neutral type and its margins are not computed; give actuator.torque_lag_s"
        )
    return generic_delayed_margins(numerator, denominator, delay, force_grid)


def actual_margins(plant: DrivePlant, controller: SpeedController) -> Margins:
    """Margins of the controller on the plant as built, the measurement delay exact."""
    return delayed_margins(*loop_polynomials(plant, controller), plant.delay_s)


# -- the delay margin -------------------------------------------------------------------
@dataclass(frozen=True)
class DelayMargin:
    """How much more measurement delay the loop takes (core.numerics.margins, module docstring).

    extra_delay_s: the extra delay at which a closed-loop root reaches the jw axis, in s for a
    physical plant (normalized time for the model (13)); inf when |L| never crosses 1; 0 when the
    loop is already unstable. frequency_rad_s: the gain crossing where that root appears (None
    with inf or 0).
    """

    extra_delay_s: float
    frequency_rad_s: float | None
    stable: bool


@dataclass(frozen=True)
class DelayedRows:
    """Exact phase margins, delay margins and stability of a stack of loops L_r,k e^{-s T_k}.

    known: False where the rational loop L_r,k is unstable, or T_k is at or beyond its delay margin;
    there the delayed loop may still be stable (a delay can stabilize) and is not decided here:
    `stable` is then False and the caller falls back to `delayed_margins` if it needs to know.
    """

    stable: np.ndarray
    known: np.ndarray
    phase_margin_deg: np.ndarray  # at the crossing whose phase is closest to -180 deg; NaN: none
    phase_margin_frequency: np.ndarray
    gain_crossings: np.ndarray  # (rows, slots), NaN-padded: those of L_r (|e^{-jwT}| = 1)
    phase_margins: np.ndarray  # (rows, slots)
    delay_margin: np.ndarray
    delay_margin_frequency: np.ndarray


def delayed_margin_rows(numerator: np.ndarray, denominator: np.ndarray, delays: np.ndarray) -> DelayedRows:
    """The rows of `DelayedRows` from loop_margins_rows of the rational parts (2-D, highest power first).

    The delay does not change |L|, so the crossings are those of L_r and the phase margins there
    drop by w T. Stability: the rational loop's delay margin theta_r is the first delay at which a
    root reaches the jw axis, so for a stable L_r the delayed loop is stable exactly when
    T < theta_r, and its delay margin is then theta_r - T (the same formula on the lowered phases).
    """
    rows = loop_margins_rows(numerator, denominator, with_poles=False)
    delays = np.asarray(delays, dtype=float)
    known = rows.stable & (delays < rows.delay_margin)
    with np.errstate(invalid="ignore"):
        pms = np.mod(rows.phase_margins - np.degrees(rows.gain_crossings * delays[:, None]) + 180.0, 360.0) - 180.0
    order = np.argmin(np.where(np.isnan(pms), np.inf, np.abs(pms)), axis=1)
    index = np.arange(pms.shape[0])
    dm, w_dm = delay_margin_rows(rows.gain_crossings, pms, known)
    return DelayedRows(
        stable=known,
        known=known | (delays == 0),
        phase_margin_deg=pms[index, order],
        phase_margin_frequency=rows.gain_crossings[index, order],
        gain_crossings=rows.gain_crossings,
        phase_margins=pms,
        delay_margin=dm,
        delay_margin_frequency=w_dm,
    )
