"""The benchmark two-mass drive and its m-IPD design by characteristic ratio assignment.

Paper 000, section 3. The plant from motor torque to motor speed is (9)
    P(s) = (s^2 + w_a^2) / (J_m s (s^2 + w_r^2)),
normalized by s* = s / w_a to (13) P_n(s*) = (s*^2 + 1) / (q s*^3 + s*).
The m-IPD controller u = [K_i/s (r - w_m) - (K_p + K_d s) w_m] / (T_d s + 1)
closes the loop with the characteristic polynomial
    (q s^3 + s)(T_d s^2 + s) + (s^2 + 1)(K_d s^2 + K_p s + K_i),       (19)-(25)
whose six coefficients (20)-(25) are linear in the four gains (26).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, overload

import numpy as np

from ...errors import InfeasibleDesign, VerificationError
from ..numerics.arrays import Coefficients, Elementwise, FloatArray, OneOrFamily
from ..poly.ratios import characteristic_ratios, coefficients_from_ratios

NOMINAL_GAMMA = (2.5, 2.0, 2.0, 2.0)  # eq. (7)
ASSIGNMENT_TOLERANCE = 1e-9
ROUNDING_LIMIT = 1e-3  # relative: rebuilt ratios that rounding may move further are refused


@overload
def _plain(value: float) -> float: ...
@overload
def _plain(value: np.ndarray) -> float | np.ndarray: ...
def _plain(value: Elementwise) -> Elementwise:
    """A Python float for a scalar, the array itself for a family."""
    return float(value) if np.ndim(value) == 0 else value


@dataclass(frozen=True)
class TwoMassPlant(Generic[OneOrFamily]):
    """Motor inertia Jm and load inertia Jl in kg m^2, shaft stiffness Ks in N m/rad.

    `TwoMassPlant` is one plant; `TwoMassPlant[Elementwise]` is a family (as in a sweep), whose
    fields may be numpy arrays.

    The normalized model (13) is the plant Jm = q, Jl = 1 - q, Ks = 1 - q,
    for which w_a = 1 and the physical and normalized gains coincide.
    """

    Jm: OneOrFamily
    Jl: OneOrFamily
    Ks: OneOrFamily
    normalized: bool = False

    @property
    def q(self) -> OneOrFamily:
        """Inertia ratio q = Jm / (Jm + Jl), eq. (12)."""
        return self.Jm / (self.Jm + self.Jl)

    @property
    def omega_a(self) -> OneOrFamily:
        """Anti-resonance w_a = sqrt(Ks / Jl) in rad/s, eq. (10)."""
        return _plain(np.sqrt(self.Ks / self.Jl))

    @property
    def omega_r(self) -> OneOrFamily:
        """Resonance w_r = sqrt(Ks (1/Jm + 1/Jl)) in rad/s, eq. (10)."""
        return _plain(np.sqrt(self.Ks * (1.0 / self.Jm + 1.0 / self.Jl)))

    @classmethod
    def from_q(cls, q: OneOrFamily) -> TwoMassPlant[OneOrFamily]:
        """The normalized model (13)-(14): w_a = 1, w_r = 1/sqrt(q)."""
        if not np.all((0.0 < np.asarray(q)) & (np.asarray(q) < 1.0)):
            raise ValueError("q must lie in (0, 1)")
        return cls(Jm=q, Jl=1.0 - q, Ks=1.0 - q, normalized=True)


@dataclass(frozen=True)
class MipdGains(Generic[OneOrFamily]):
    """The m-IPD gains of one plant, or (`MipdGains[Elementwise]`) arrays of them for a family."""

    Kp: OneOrFamily
    Ki: OneOrFamily
    Kd: OneOrFamily
    Td: OneOrFamily


@dataclass(frozen=True)
class TauChoice:
    """The two roots of (32), the limits (30)-(31), and which root was used and why."""

    tau1: float
    tau2: float
    tau_min: float
    tau_max: float
    chosen: str
    reason: str

    @property
    def value(self) -> float:
        return self.tau1 if self.chosen == "tau1" else self.tau2


@dataclass(frozen=True)
class TwoMassDesign:
    """A speed controller of the family `controller` (m-ipd, i-pd or ip) for the two-mass plant.

    The I-PD and IP controllers are m-IPD with Td = 0, and with Td = Kd = 0.
    """

    plant: TwoMassPlant
    gamma: tuple[float, ...]
    tau: TauChoice
    coefficients: tuple[float, ...]  # a_n .. a_0 of the closed loop, e.g. (20)-(25)
    gains: MipdGains  # normalized K*, eq. (26)
    physical_gains: MipdGains  # eqs. (15)-(18)
    assignment_error: float  # max relative error of the rebuilt loop's gamma and tau
    controller: str = "m-ipd"
    free: tuple[str, ...] = ()  # ratios set by tau instead of assigned

    @property
    def tau_physical_s(self) -> float:
        """tau in seconds: normalized time t* = w_a t."""
        return self.tau.value / self.plant.omega_a


def q_lower_bound(gamma: Sequence[float]) -> float:
    """Smallest q with a real tau: q >= 4 / (g4 g3^2 g2), the general form of (34)."""
    g1, g2, g3, g4 = gamma
    return 4.0 / (g4 * g3**2 * g2)


def tau_limits(gamma: Sequence[float]) -> tuple[float, float]:
    """(tau_min, tau_max) of (30)-(31) with the misprint corrected (g3 inside the root).

    a_0 > 0 in (29) requires tau^4/(g3 g2^2 g1^3) - tau^2/g1 + 1 < 0, a quadratic
    in tau^2 with roots g1^2 g2^2 g3 (1 -+ sqrt(1 - rho)) / 2, rho = 4/(g3 g2^2 g1).
    The small root is written as g1^2 g2^2 g3 rho / (2 (1 + sqrt(1 - rho))) to
    avoid cancellation.
    """
    g1, g2, g3, g4 = (float(g) for g in gamma)
    try:
        rho = 4.0 / (g3 * g2**2 * g1)
        scale = g1**2 * g2**2 * g3 / 2.0
    except (OverflowError, ZeroDivisionError):
        rho = scale = math.inf
    if not (math.isfinite(scale) and rho > 0.0):
        raise InfeasibleDesign(f"gamma = {list(gamma)} takes the limits (30)-(31) of tau out of floating point")
    if rho > 1.0:
        raise InfeasibleDesign(
            f"no time constant gives a positive K_i* for gamma = {list(gamma)}: "
            f"4/(g3 g2^2 g1) = {rho:.6g} exceeds 1 (eqs. 29-31)"
        )
    root = math.sqrt(1.0 - rho)
    return math.sqrt(scale * rho / (1.0 + root)), math.sqrt(scale * (1.0 + root))


def tau_roots_unchecked(q: Elementwise, gamma: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The roots tau1 >= tau2 of (32), elementwise over q; NaN where q < the bound.

    tau^2 = q g4 g3^2 g2^2 g1^2 (1 +- sqrt(1 - b/q)) / 2 with b = q_lower_bound;
    the smaller root is written as (...) (b/q) / (1 + sqrt(1 - b/q)), so that it
    keeps full precision, and q = b gives the double root exactly.
    """
    g1, g2, g3, g4 = gamma
    bound = q_lower_bound(gamma)
    q = np.asarray(q, dtype=float)
    with np.errstate(invalid="ignore"):
        root = np.sqrt((q - bound) / q)
    scale = q * g4 * g3**2 * g2**2 * g1**2 / 2.0
    return np.sqrt(scale * (1.0 + root)), np.sqrt(scale * (bound / q) / (1.0 + root))


def distinct_digits(value: float, other: float, least: int = 6) -> tuple[str, str]:
    """value and other with the fewest significant digits (at least `least`) that tell them apart."""
    for digits in range(least, 18):
        a, b = f"{value:.{digits}g}", f"{other:.{digits}g}"
        if a != b or value == other:
            return a, b
    return repr(value), repr(other)


def tau_roots(q: float, gamma: Sequence[float]) -> tuple[float, float]:
    """The roots tau1 >= tau2 of (32); InfeasibleDesign below the bound of (34)."""
    bound = q_lower_bound(gamma)
    if q < bound:
        shown_q, shown_bound = distinct_digits(q, bound)
        raise InfeasibleDesign(
            f"no m-IPD design: q = {shown_q} is below the bound 4/(g4 g3^2 g2) = {shown_bound} "
            f"of eq. (34) for gamma = {list(gamma)}, so (32) has no real tau. "
            "For a small inertia ratio the paper uses the IP controller: set `controller: ip` in the spec."
        )
    tau1, tau2 = tau_roots_unchecked(q, gamma)
    return float(tau1), float(tau2)


def admissible(tau: Elementwise, tau_min: float, tau_max: float) -> bool | np.ndarray:
    """a_0 > 0 in (29): tau strictly inside (tau_min, tau_max); elementwise."""
    return (tau_min < tau) & (tau < tau_max)


@overload
def a0_from_tau(q: float, tau: float, gamma: Sequence[float]) -> float: ...
@overload
def a0_from_tau(q: Elementwise, tau: Elementwise, gamma: Sequence[float]) -> Elementwise: ...
def a0_from_tau(q: Elementwise, tau: Elementwise, gamma: Sequence[float]) -> Elementwise:
    """a_0 of (29), a_0 = (1 - q) / (tau^2/g1 - tau^4/(g3 g2^2 g1^3) - 1); elementwise.

    Only gamma_1..gamma_3 enter, so it also serves m-IPD with gamma_4 free."""
    g1, g2, g3 = gamma[:3]
    return (1.0 - q) / (tau**2 / g1 - tau**4 / (g3 * g2**2 * g1**3) - 1.0)  # (29)


def characteristic_coefficients(q: float, tau: float, gamma: Sequence[float]) -> np.ndarray:
    """a5..a0 of (20)-(25) for tau, with a_0 from (29)."""
    return coefficients_from_ratios(gamma, tau, a0_from_tau(q, tau, gamma))


def characteristic_coefficients_rows(q: np.ndarray, tau: np.ndarray, gamma: Sequence[float]) -> np.ndarray:
    """characteristic_coefficients for arrays of q and tau: shape (len(q), 6), a5..a0 per row.

    Each row is a_0(q, tau) times the unit polynomial of (A.8) at tau, a_k = a_0 tau^k u_k.
    """
    unit = coefficients_from_ratios(gamma, 1.0, 1.0)  # u5..u0
    powers = np.arange(unit.size - 1, -1, -1)
    a0 = np.asarray(a0_from_tau(q, tau, gamma))
    rows: np.ndarray = a0[:, None] * unit[None, :] * tau[:, None] ** powers[None, :]
    return rows


@overload
def gains_from_coefficients(coefficients: Coefficients, q: float) -> MipdGains: ...
@overload
def gains_from_coefficients(coefficients: FloatArray, q: FloatArray) -> MipdGains[Elementwise]: ...
def gains_from_coefficients(coefficients: Coefficients, q: Elementwise) -> MipdGains | MipdGains[Elementwise]:
    """Solve (26) for the normalized gains: of one plant (a5..a0 and a float q), or of a family
    (rows of a5..a0 and one q per row).

    Rows 1, 2, 5 and 6 of (26) give K_i* = a0, K_p* = a1, K_d* = a4 - q and
    T_d* = a5 / q directly; rows 3 and 4 are the consistency conditions (27)-(28),
    checked afterwards on the rebuilt loop.
    """
    a = np.asarray(coefficients, dtype=float)
    a5, a4, a1, a0 = a[..., 0], a[..., 1], a[..., 4], a[..., 5]
    return MipdGains(Kp=_plain(a1), Ki=_plain(a0), Kd=_plain(a4 - q), Td=_plain(a5 / q))


def physical_gains(gains: MipdGains[OneOrFamily], plant: TwoMassPlant[OneOrFamily]) -> MipdGains[OneOrFamily]:
    """Eqs. (15)-(18); (17) read as K_d = K_d* Jm / q, by the same normalization."""
    q, wa, jm = plant.q, plant.omega_a, plant.Jm
    return MipdGains(
        Kp=gains.Kp * jm * wa / q,  # (15)
        Ki=gains.Ki * jm * wa**2 / q,  # (16)
        Kd=gains.Kd * jm / q,  # (17), corrected
        Td=gains.Td / wa,  # (18)
    )


def loop_polynomial_rows(q: Elementwise, gains: MipdGains[OneOrFamily]) -> tuple[np.ndarray, np.ndarray]:
    """Numerators and denominators of the normalized loop (35), one row per q (q and the gains
    numbers or arrays), highest power first:

        L = (s^2 + 1)(K_d s^2 + K_p s + K_i) / ((q s^3 + s)(T_d s^2 + s)).
    """
    q = np.atleast_1d(np.asarray(q, dtype=float))
    Kp, Ki, Kd, Td = (
        np.broadcast_to(np.asarray(getattr(gains, name), dtype=float), q.shape) for name in ("Kp", "Ki", "Kd", "Td")
    )
    numerator = np.stack([Kd, Kp, Ki + Kd, Kp, Ki], axis=1)
    ones, zeros = np.ones_like(q), np.zeros_like(q)
    denominator = np.stack([q * Td, q, Td, ones, zeros, zeros], axis=1)
    return numerator, denominator


def closed_loop_rows(q: Elementwise, gains: MipdGains[OneOrFamily]) -> np.ndarray:
    """Characteristic polynomials (19) per row: numerator + denominator of (35), all of width 6."""
    numerator, denominator = loop_polynomial_rows(q, gains)
    closed: np.ndarray = denominator.copy()
    closed[:, 1:] += numerator
    return closed


def loop_polynomials(q: float, gains: MipdGains) -> tuple[np.ndarray, np.ndarray]:
    """The loop (35) of one plant: loop_polynomial_rows with one row."""
    numerator, denominator = loop_polynomial_rows(q, gains)
    return numerator[0], denominator[0]


def closed_loop_polynomial(q: float, gains: MipdGains) -> np.ndarray:
    """Characteristic polynomial of (19) of one plant, leading zeros dropped (IP, I-PD: Td = 0 lowers the degree)."""
    closed: np.ndarray = np.trim_zeros(closed_loop_rows(q, gains)[0], "f")
    return closed


def output_numerators(gains: MipdGains) -> dict[str, np.ndarray]:
    """Numerators of the reference-to-speed responses over (19): load K_i*, drive K_i*(s^2+1)."""
    return {"load": np.array([gains.Ki]), "drive": gains.Ki * np.array([1.0, 0.0, 1.0])}


def _choose_tau(q: float, gamma: Sequence[float]) -> TauChoice:
    tau_min, tau_max = tau_limits(gamma)
    tau1, tau2 = tau_roots(q, gamma)

    def why_not(tau: float) -> str:
        side = "above tau_max" if tau >= tau_max else "below tau_min"
        shown, limit = distinct_digits(tau, tau_max if tau >= tau_max else tau_min)
        return f"{shown} lies {side} = {limit}, so a0 < 0 in (29)"

    if admissible(tau2, tau_min, tau_max):
        if tau1 == tau2:
            reason = "tau1 = tau2: (32) has a double root at the bound of (34)"
        elif admissible(tau1, tau_min, tau_max):
            reason = "tau1 is admissible too but gives the slower response; tau2 is the paper's choice"
        else:
            reason = "tau1 not used: " + why_not(tau1)
        return TauChoice(tau1, tau2, tau_min, tau_max, "tau2", reason)
    if admissible(tau1, tau_min, tau_max):
        return TauChoice(tau1, tau2, tau_min, tau_max, "tau1", "tau2 not used: " + why_not(tau2))
    raise InfeasibleDesign(
        f"no m-IPD design for q = {q:.6g}, gamma = {list(gamma)}: neither root of (32) is admissible "
        f"(tau1 {why_not(tau1)}; tau2 {why_not(tau2)})."
    )


def assignment_error(closed_high_first: np.ndarray, gamma: Sequence[float], tau: Elementwise) -> Elementwise:
    """Largest relative error of the ratios and tau of closed-loop polynomials (one per row,
    or a single one) against the assignment."""
    rows = np.atleast_2d(closed_high_first)
    achieved = np.column_stack((characteristic_ratios(rows), rows[:, -2] / rows[:, -1]))
    wanted = np.column_stack(
        (
            np.broadcast_to(np.asarray(gamma, float), (rows.shape[0], len(gamma))),
            np.broadcast_to(np.asarray(tau, float), rows.shape[0]),
        )
    )
    error = np.max(np.abs(achieved / wanted - 1.0), axis=1)
    return error if np.ndim(closed_high_first) == 2 else float(error[0])


def rounding_condition(closed_high_first: np.ndarray, magnitude_high_first: np.ndarray) -> Elementwise:
    """max_k (sum of |terms| of a_k) / |a_k|: how much rounding the rebuilt coefficients can carry.

    Near q = 1 every a_k shrinks like 1 - q while a_4 = q + K_d* still adds terms of size q,
    so the rebuilt loop can only be as exact as eps times this ratio.
    """
    condition: Elementwise = np.max(np.abs(magnitude_high_first) / np.abs(closed_high_first), axis=-1)
    return condition


def check_assignment(error: Elementwise, condition: Elementwise, context: str) -> None:
    """Raise VerificationError when the error exceeds 1e-9 and the rounding bound of the
    rebuilt loop: that can only mean a bug in the design equations. InfeasibleDesign first when
    that bound itself passes ROUNDING_LIMIT (a coefficient of (19) cancels to nothing, as
    a_4 = q + K_d* does for gamma = [1e8, 1e8, 1e8, 1e8]): the numbers have left floating point."""
    bound = 64 * np.finfo(float).eps * np.asarray(condition)
    if not np.all(bound <= ROUNDING_LIMIT):  # NaN and inf included
        lost = np.ravel(np.where(np.isfinite(bound), bound, np.inf))
        worst = int(np.argmax(lost))
        raise InfeasibleDesign(
            f"the numbers leave floating point for {context}: a coefficient of the rebuilt loop (19) is smaller "
            f"than the rounding of the terms that sum to it (as a_4 = q + Kd* when a_4 << q), so the gains "
            f"cannot carry the assigned ratios to {ROUNDING_LIMIT:g} (rounding bound "
            f"{'unbounded' if not np.isfinite(lost[worst]) else format(float(lost[worst]), '.3g')}); "
            "choose ratios closer to the nominal [2.5, 2, 2, 2]"
        )
    tolerance = np.maximum(ASSIGNMENT_TOLERANCE, bound)
    excess = np.asarray(error) / tolerance
    if not np.max(excess) <= 1.0:
        worst = int(np.argmax(excess)) if excess.ndim else 0
        raise VerificationError(
            f"internal check failed: the loop rebuilt from the gains misses the assigned gamma and tau "
            f"by {float(np.ravel(error)[worst]):.3g} (relative, above {float(np.ravel(tolerance)[worst]):.3g}) for {context}"
        )


def verify_assignment(q: float, gains: MipdGains, gamma: Sequence[float], tau: float) -> float:
    """Rebuild (19) from the gains and compare its ratios and tau with the assignment."""
    closed = closed_loop_polynomial(q, gains)
    magnitude = closed_loop_polynomial(abs(q), MipdGains(abs(gains.Kp), abs(gains.Ki), abs(gains.Kd), abs(gains.Td)))
    with np.errstate(divide="ignore", invalid="ignore"):  # a coefficient cancelled to 0: refused below
        error = float(assignment_error(closed, gamma, tau))
        condition = rounding_condition(closed, magnitude)
    check_assignment(error, condition, f"q = {q!r}, gamma = {list(gamma)}")
    return error


NEGLIGIBLE_LOAD = 1e-12


def require_two_masses(plant: TwoMassPlant) -> float:
    """q, or InfeasibleDesign when the load share 1 - q is below 1e-12: a0 of (29) is then lost
    to rounding and there is no two-mass resonance left to design for."""
    q = plant.q
    if not (0.0 < q and 1.0 - q > NEGLIGIBLE_LOAD):
        raise InfeasibleDesign(
            f"q = Jm/(Jm+Jl) = {q!r}: the load inertia is negligible beside the motor's "
            f"(1 - q below {NEGLIGIBLE_LOAD:g}), so there is no two-mass resonance to design for"
        )
    return q


def design_mipd(plant: TwoMassPlant, gamma: Sequence[float] = NOMINAL_GAMMA) -> TwoMassDesign:
    """The m-IPD design of paper 000, steps (12) -> (32) -> (29) -> (26) -> (15)-(18)."""
    gamma = tuple(float(g) for g in gamma)
    if len(gamma) != 4 or not all(g > 0 for g in gamma):
        raise ValueError("m-IPD needs four positive ratios gamma_1..gamma_4")
    q = require_two_masses(plant)
    tau = _choose_tau(q, gamma)
    coefficients = characteristic_coefficients(q, tau.value, gamma)
    gains = gains_from_coefficients(coefficients, q)
    error = verify_assignment(q, gains, gamma, tau.value)
    return TwoMassDesign(
        plant=plant,
        gamma=gamma,
        tau=tau,
        coefficients=tuple(float(c) for c in coefficients),
        gains=gains,
        physical_gains=physical_gains(gains, plant),
        assignment_error=error,
    )
