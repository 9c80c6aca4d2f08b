"""Sampled implementation of a two-mass speed controller (`cdm design --sample-time`).

The controller u = C_r r - C_y w_m, with C_r = K_i/(s (T_d s + 1)) and
C_y = (K_d s^2 + K_p s + K_i)/(s (T_d s + 1)) in physical units, is discretized
in numpy (Tustin or zero-order hold, see _discretize); both parts share one denominator, which
gives one difference equation. The plant is discretized exactly for a torque
held over each sample (zero-order hold). The sampled loop L(z) = C_y(z) P(z)
is then checked like the continuous one: closed-loop poles inside the unit
circle, margins and Ms, Mt on the unit circle, and the step metrics at the
sampling instants (crossings interpolated linearly between samples).

Margins are those of margins.sampled_margins: the loop is written in w,
z = (1 + w)/(1 - w), straight from the state space (no z-domain polynomial,
whose roots crowd at z = 1), so the unit circle is the imaginary w axis and
z = 1, z = -1 (the Nyquist frequency) are its limits w = 0 and w -> inf.
Crossings at the plant's poles and zeros on the unit circle (the images of
+-j w_r and +-j w_a) are discarded as in the continuous case.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np

from ...errors import CdmError
from ..numerics.sampling import controllable_realization as _controllable
from ..numerics.sampling import tustin_in_w
from ..numerics.sampling import zoh as _zoh
from ..numerics.sampling import zoh_in_w as _zoh_in_w
from ..response import SETTLING_BAND
from .twomass import TwoMassDesign

if TYPE_CHECKING:
    from ..numerics.margins import Margins
    from .assessment import Check, Requirements

# (A, B, C, D) of a realization.
StateSpace = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class Gains(Protocol):
    """The physical gains of an m-IPD controller (MipdGains, SampledController)."""

    @property
    def Kp(self) -> float: ...
    @property
    def Ki(self) -> float: ...
    @property
    def Kd(self) -> float: ...
    @property
    def Td(self) -> float: ...


Method = Literal["tustin", "zoh"]
SAMPLES_PER_RESONANCE = 10  # advisable at least: w_r T <= 2 pi / 10


@dataclass(frozen=True)
class SampledMetrics:
    rise_time_s: float | None
    settling_time_s: float | None
    overshoot_pct: float | None


@dataclass(frozen=True)
class SampledDesign:
    sample_time_s: float
    method: Method
    denominator: tuple[float, ...]  # a_0 = 1, a_1, ... of u[k], u[k-1], ...
    reference_numerator: tuple[float, ...]  # b_r of r[k], r[k-1], ...
    feedback_numerator: tuple[float, ...]  # b_y of w_m[k], w_m[k-1], ...
    stable: bool
    largest_pole_magnitude: float
    phase_margin_deg: float | None
    gain_margin: float | None
    ms: float
    mt: float
    load: SampledMetrics
    drive: SampledMetrics
    warnings: tuple[str, ...]
    checks: tuple[Check, ...] = ()  # the spec's requirements on the sampled loop
    degenerate: bool = False  # phase margin < 1 deg, or Ms or Mt > 100

    @property
    def all_met(self) -> bool:
        return self.stable and not self.degenerate and all(c.met for c in self.checks)

    def difference_equation(self) -> str:
        """u[k] = -a1 u[k-1] - ... + b_r0 r[k] + ... - b_y0 w_m[k] - ..., with full precision."""
        terms = [f"{-a!r}*u[k-{i}]" for i, a in enumerate(self.denominator) if i > 0 and a != 0]
        terms += [f"{b!r}*r[k{'-' + str(i) if i else ''}]" for i, b in enumerate(self.reference_numerator) if b != 0]
        terms += [f"{-b!r}*w_m[k{'-' + str(i) if i else ''}]" for i, b in enumerate(self.feedback_numerator) if b != 0]
        return "u[k] = " + " + ".join(terms).replace("+ -", "- ")


def _discretize(
    num: Sequence[float] | np.ndarray, den: Sequence[float] | np.ndarray, sample_time: float, method: Method
) -> tuple[np.ndarray, np.ndarray]:
    """The sampled num/den: Tustin, s = (2/T)(z - 1)/(z + 1) substituted into the
    polynomials, or the zero-order hold of its canonical realization. Highest power first;
    the numerator without leading zeros."""
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    n = den.size - 1
    if method == "tustin":
        k = 2.0 / sample_time

        def substitute(p: np.ndarray) -> np.ndarray:
            out = np.zeros(n + 1)
            for power, coefficient in enumerate(p[::-1]):  # coefficient of s^power
                term = np.polymul(np.poly(np.ones(power)), np.poly(-np.ones(n - power)))
                out = np.polyadd(out, coefficient * k**power * term)
            return out

        numerator, denominator = substitute(num), substitute(den)
        numerator, denominator = numerator / denominator[0], denominator / denominator[0]
    else:
        a, b, c, d = _controllable(num, den)
        phi, gamma = _zoh(a, b, sample_time)
        # den = det(zI - Phi); num = den(z) H(z) from the Markov parameters h_0 = D, h_k = C Phi^(k-1) Gamma:
        # num_j = sum_i den_i h_(j-i). (scipy's ss2tf forms det(zI - Phi + Gamma C) - det(zI - Phi), which
        # loses the digits of a small numerator such as K_i T^2 to cancellation.)
        denominator = np.poly(phi)
        markov, state = [d[0, 0]], gamma
        for _ in range(n):
            markov.append(float((c @ state)[0, 0]))
            state = phi @ state
        numerator = np.array([sum(denominator[i] * markov[j - i] for i in range(j + 1)) for j in range(n + 1)])
    numerator = np.atleast_1d(numerator)
    return np.trim_zeros(numerator, "f") if numerator.any() else numerator, np.asarray(denominator, dtype=float)


def _metrics(y: np.ndarray, sample_time: float, stable: bool) -> SampledMetrics:
    if not stable:
        return SampledMetrics(None, None, None)
    final = y[-1]
    t = np.arange(y.size) * sample_time
    rel = y / final

    def crossing(level: float) -> float:
        k = int(np.argmax(rel >= level))
        if k == 0:
            return 0.0
        return float(t[k - 1] + (level - rel[k - 1]) / (rel[k] - rel[k - 1]) * sample_time)

    outside = np.nonzero(np.abs(rel - 1.0) > SETTLING_BAND)[0]
    settling = float(t[outside[-1] + 1]) if outside.size else 0.0
    return SampledMetrics(crossing(0.9) - crossing(0.1), settling, max(float(rel.max()) - 1.0, 0.0) * 100.0)


def _step_states(a: np.ndarray, b: np.ndarray, count: int) -> np.ndarray:
    """x[k] for x[k+1] = A x[k] + b, x[0] = 0, k < count: by the modes of A when they are well
    conditioned (x[k] = V diag((l^k - 1)/(l - 1)) V^-1 b), else step by step."""
    values, vectors = np.linalg.eig(a)
    if np.linalg.cond(vectors) < 1e8 and np.all(np.abs(values - 1.0) > 1e-12):
        weights = np.linalg.solve(vectors, b)
        k = np.arange(count)[:, None]
        modal: np.ndarray = (((values[None, :] ** k - 1.0) / (values - 1.0)[None, :]) * weights[None, :]) @ vectors.T
        return modal
    states = np.zeros((count, b.size))
    for i in range(1, count):
        states[i] = a @ states[i - 1] + b
    return states


def _controller_in_w(g: Gains, sample_time: float, method: Method) -> tuple[np.ndarray, np.ndarray]:
    """C_y = (Kd s^2 + Kp s + Ki) / (s (Td s + 1)) in w: Tustin is s = (2/T) w exactly; ZOH by _zoh_in_w."""
    num = np.array([g.Kd, g.Kp, g.Ki])
    den = np.asarray(np.polymul([1.0, 0.0], [g.Td, 1.0]) if g.Td else np.array([1.0, 0.0]), dtype=np.float64)
    if method == "tustin":
        return tustin_in_w(num, den, sample_time)
    a, b, c, d = _observable(np.concatenate((np.zeros(den.size - num.size), num)) if den.size > num.size else num, den)
    return _zoh_in_w(a, b, c, float(np.squeeze(d)), sample_time)


def _sampled_margins(
    design: TwoMassDesign,
    a_p: np.ndarray,
    b_p: np.ndarray,
    drive: np.ndarray,
    sample_time: float,
    method: Method,
    loop_at: Callable[[np.ndarray], np.ndarray],
    controller_z: Sequence[np.ndarray],
) -> Margins:
    """Margins of L = C_y P on the unit circle, z = +-1 included, exactly in w (margins.sampled_margins);
    each crossing and peak is checked against L evaluated directly in z, and refused when they differ by
    more than 1e-6 plus the rounding error of the z-domain controller polynomials there."""
    from ..numerics.margins import checked_sampled_margins

    plant_num, plant_den = _zoh_in_w(a_p, b_p, drive, 0.0, sample_time)
    controller_num, controller_den = _controller_in_w(design.physical_gains, sample_time, method)
    num, den = np.polymul(controller_num, plant_num), np.polymul(controller_den, plant_den)

    def tolerance(w: np.ndarray) -> np.ndarray:
        z = np.exp(1j * w * sample_time)
        # Its coefficients cancel where the roots crowd at z = 1: that error is the check's own.
        own = 16 * np.finfo(float).eps * sum(np.sum(np.abs(c)) / np.abs(np.polyval(c, z)) for c in controller_z)
        allowed: np.ndarray = np.asarray(1e-6 + own)
        return allowed

    def refusal(error: float) -> str:
        return (
            f"the margins of the loop sampled every {sample_time:g} leave floating point: the loop in w and "
            f"in z differ by {error:.2g} (relative); a sample time nearer the loop's time scale keeps them"
        )

    return checked_sampled_margins(num, den, sample_time, loop_at, tolerance, refusal)


def _plant_state_space(design: TwoMassDesign) -> tuple[np.ndarray, np.ndarray]:
    """The two-mass plant in its physical states [w_m, w_l, twist]: Jm w_m' = T - Ks twist,
    Jl w_l' = Ks twist, twist' = w_m - w_l; a well-conditioned realization of (9)."""
    p = design.plant
    a = np.array([[0.0, 0.0, -p.Ks / p.Jm], [0.0, 0.0, p.Ks / p.Jl], [1.0, -1.0, 0.0]])
    b = np.array([[1.0 / p.Jm], [0.0], [0.0]])
    return a, b


def _observable(numerator: np.ndarray, denominator: np.ndarray) -> StateSpace:
    """Observable canonical (A, B, C, D) of numerator/denominator: A and C depend on the
    denominator only, so two inputs over one denominator share them."""
    a, b, c, d = _controllable(numerator, denominator)
    return a.T, c.T, b.T, d


def sample_design(
    design: TwoMassDesign,
    sample_time: float,
    method: Method = "tustin",
    requirements: Requirements | None = None,
    output: str = "load",
) -> SampledDesign:
    """Discretize the physical controller, close the loop with the exact ZOH plant, and check it."""
    plant, g = design.plant, design.physical_gains
    if g.Td == 0 and g.Kd != 0:
        raise CdmError(
            "the i-pd controller has a pure derivative (Td = 0), which has no sampled form; "
            "use m-ipd, whose filter 1/(Td s + 1) makes it proper"
        )
    controller_den = np.polymul([1.0, 0.0], [g.Td, 1.0]) if g.Td else np.array([1.0, 0.0])
    by, ad = _discretize([g.Kd, g.Kp, g.Ki], controller_den, sample_time, method)
    br, ad_r = _discretize([g.Ki], controller_den, sample_time, method)
    br = br * (ad[0] / ad_r[0])  # the same denominator, scaled alike
    by, br, ad = by / ad[0], br / ad[0], ad / ad[0]

    def pad(p: np.ndarray) -> np.ndarray:
        return np.concatenate((np.zeros(ad.size - p.size), p))

    a_c, b_y, c_c, d_y = _observable(pad(by), ad)
    _, b_r, _, d_r = _observable(pad(br), ad)

    a_p, b_p = _plant_state_space(design)
    phi, gamma = _zoh(a_p, b_p, sample_time)
    drive = np.array([[1.0, 0.0, 0.0]])  # w_m; the load speed is the second state
    # Closed loop, u = C_c x_c + D_r r - D_y w_m, with w_m = drive x_p (the plant has no feedthrough).
    a_cl = np.block([[phi - gamma @ (d_y * drive), gamma @ c_c], [-b_y @ drive, a_c]])
    b_cl = np.concatenate((gamma @ d_r, b_r)).ravel()
    poles = np.linalg.eigvals(a_cl)
    largest = float(np.max(np.abs(poles)))
    stable = largest < 1.0

    def loop_at(w: np.ndarray) -> np.ndarray:
        """L = C_y(z) P(z) on the unit circle: the plant by solving (zI - phi) x = gamma."""
        z = np.exp(1j * np.asarray(w, dtype=float) * sample_time)
        shape = np.shape(z)
        zf = np.atleast_1d(z).ravel()
        states = np.linalg.solve(zf[:, None, None] * np.eye(3) - phi, np.broadcast_to(gamma, (zf.size, 3, 1)))
        plant_z = states[:, 0, 0]
        loop: np.ndarray = (np.polyval(by, zf) / np.polyval(ad, zf) * plant_z).reshape(shape)
        return loop

    margins = _sampled_margins(design, a_p, b_p, drive, sample_time, method, loop_at, (by, ad))
    # At the edge the eigenvalues and the Routh test of the w-domain loop can disagree: not usable.
    undecided = margins.stable != stable
    stable = stable and not undecided
    pm, gm, ms, mt = margins.phase_margin_deg, margins.gain_margin, margins.ms, margins.mt
    slowest = -math.log(largest) / sample_time if 0 < largest < 1 else None
    count = int(min(max(12.0 / (slowest * sample_time), 200), 400_000)) if slowest else 200
    states = _step_states(a_cl, b_cl, count).real if stable else np.zeros((count, a_cl.shape[0]))
    responses = {name: _metrics(states[:, index], sample_time, stable) for name, index in (("drive", 0), ("load", 1))}
    warnings = _sampling_warnings(plant.omega_r, sample_time, largest, stable, undecided)
    checks, degenerate = _sampled_checks(responses[output], margins, stable, sample_time, requirements, warnings)
    return SampledDesign(
        sample_time_s=sample_time,
        method=method,
        denominator=tuple(float(a) for a in ad),
        # padded to the denominator's length, so that b_r[i] multiplies r[k-i]: a strictly proper
        # sampled part (ZOH of K_i/(s (Td s + 1))) starts at r[k-1]
        reference_numerator=tuple(float(b) for b in pad(br)),
        feedback_numerator=tuple(float(b) for b in pad(by)),
        stable=stable,
        largest_pole_magnitude=largest,
        phase_margin_deg=pm,
        gain_margin=gm,
        ms=ms,
        mt=mt,
        load=responses["load"],
        drive=responses["drive"],
        warnings=tuple(warnings),
        checks=tuple(checks),
        degenerate=degenerate,
    )


def _sampling_warnings(wr: float, sample_time: float, largest: float, stable: bool, undecided: bool) -> list[str]:
    """A sample time slow for the resonance, and a sampled loop on the stability boundary or unstable."""
    warnings = []
    if wr * sample_time > 2 * math.pi / SAMPLES_PER_RESONANCE:
        warnings.append(
            f"T = {sample_time:g} s is slow for w_r = {wr:.4g} rad/s: {2 * math.pi / (wr * sample_time):.3g} samples "
            f"per resonance period, fewer than {SAMPLES_PER_RESONANCE}; the sampled loop departs from the design"
        )
    if undecided:
        warnings.append(
            f"the sampled loop is on the stability boundary: its largest pole has |z| = {largest!r}, "
            "and the Routh test of the loop in w disagrees with that; it is treated as unstable"
        )
    elif not stable:
        warnings.append(f"the sampled loop is unstable: a closed-loop pole has |z| = {largest:.6g}")
    return warnings


def _sampled_checks(
    metrics: SampledMetrics,
    margins: Margins,
    stable: bool,
    sample_time: float,
    requirements: Requirements | None,
    warnings: list[str],
) -> tuple[list[Check], bool]:
    """(the spec's requirements checked on the loop as implemented, degenerate); an unstable loop has no
    margins. A degenerate loop's note is appended to `warnings`."""
    from .assessment import Requirements, degenerate_note, is_degenerate, requirement_checks

    pm, gm, ms, mt = margins.phase_margin_deg, margins.gain_margin, margins.ms, margins.mt
    kept = [value if stable else None for value in (pm, gm, ms, mt)]
    checks = requirement_checks(requirements or Requirements(), metrics.overshoot_pct, metrics.settling_time_s, *kept)
    degenerate = stable and is_degenerate(pm, ms, mt)
    if degenerate:
        edge = (
            f"the loop sampled every {sample_time:g} is on the edge of stability; a shorter sample time, "
            "or a more robust continuous design"
        )
        warnings.append(degenerate_note(pm, ms, mt, edge))
    return checks, degenerate
