"""The sampled loop on the drive as built: margins, delay margin, step and load-step figures
(`cdm design --sample-time`, `discrete.actual`).

The loop is broken at the controller's input, the measured speed:
    L(z) = C_y(z) z^-(N + D) P_m(z),
C_y the Tustin feedback part of core.drive.sampled_controller (the controller `cdm export` writes),
N the computation delay, and z^-D P_m(z) the drive from the held command to the delayed
measurement, exactly (core.drive.sampled_simulation: zero-order hold of the drive with its damping,
friction and torque lag; the measurement delay (d + phi) T by the modified z-transform,
P_m = c_p (zI - Phi)^-1 Gamma + d_p with c_p = c e^(A (1 - phi) T) for phi > 0).

Margins as core.drive.discrete does them: the loop is written in w, z = (1 + w)/(1 - w), and
margins.sampled_margins finds every crossing exactly on the imaginary w axis (z = 1 and
z = -1 included). The plant in w is taken from Psi = int_0^T e^(A t) dt, so that
Phi - I = A Psi keeps its digits at a fast sample time; z^-1 = (1 - w)/(1 + w). Each crossing
and peak is checked against L evaluated directly in z (solves with zI - Phi), and refused
beyond 1e-6. Stability comes from the eigenvalues of the closed loop
(sampled_simulation.linear_loop) and must agree with the w-domain Routh test.

The delay margin is the smallest added loop delay that closes a phase margin, PM_i / w_i over
the |L| = 1 crossings; in samples it is exact for whole samples (z^-n = e^(-j w n T)). Step and
load-step figures are the samples of the linear loop (no torque limit) from
core.drive.sampled_simulation, with the metrics of core.drive.as_built_response: from rest under
a constant input they follow z[k+1] = M z[k] + f of the loop's matrix (linear_runs), which equals
the exported controller run sample by sample (simulate_sampled) to round-off.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.linalg import expm
from ..numerics.margins import Margins
from ..response import StepMetrics
from .as_built import DrivePlant
from .sampled_controller import SampledController
from .sampled_simulation import drive_state_space, linear_loop, linear_runs, sampled_plant, simulate_sampled

if TYPE_CHECKING:
    from .as_built_response import DisturbanceMetrics
    from .assessment import Check, Requirements

_CHECK = 1e-6  # relative agreement of L in w and in z at each crossing and peak
_MAX_SAMPLES = 400_000
MAX_DELAY_SAMPLES = 20  # z^-n as ((1 - w)/(1 + w))^n: beyond, the coefficients of (1 + w)^n exceed 1e5


@dataclass(frozen=True)
class SampledActual:
    """The sampled loop on the drive as built; times in s, frequencies in rad/s."""

    sample_time_s: float
    computation_delay: int
    stable: bool
    largest_pole_magnitude: float
    margins: Margins | None  # None when unstable
    delay_margin_s: float | None
    load: StepMetrics | None
    drive: StepMetrics | None
    disturbance: dict[str, DisturbanceMetrics] | None  # {"load", "drive"}: after the load-torque step
    load_torque: float
    warnings: tuple[str, ...] = ()
    load_step_torque_peak: float | None = None  # max |motor torque| of the load step, N m (exact at the samples)

    @property
    def delay_margin_samples(self) -> float | None:
        return None if self.delay_margin_s is None else self.delay_margin_s / self.sample_time_s


def _plant_in_w(plant: DrivePlant, sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    """P_m(z) of the held command to the measurement, as polynomials in w (module docstring)."""
    a, b = drive_state_space(plant)
    b = b[:, :1]
    n = a.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n], block[:n, n:] = a * sample_time, np.eye(n) * sample_time
    psi = expm(block)[:n, n:]
    change = a @ psi  # Phi - I
    middle = 2.0 * np.eye(n) + change  # I + Phi
    a_w, b_w = np.linalg.solve(middle, change), np.linalg.solve(middle, psi @ b)
    model = sampled_plant(plant, sample_time)
    c_p, d_p = model.c_p, float(model.d_p[0])
    den = np.poly(a_w)
    num = np.poly(a_w - np.outer(b_w, c_p)) - den  # c (wI - A)^-1 b = (det(wI - A + b c) - det(wI - A)) / det
    return np.polyadd(np.polymul([-1.0, 1.0], num), d_p * den), den


def loop_in_w(
    plant: DrivePlant, controller: SampledController, computation_delay: int
) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of L in w, highest power first."""
    from .discrete import _controller_in_w

    plant_num, plant_den = _plant_in_w(plant, controller.sample_time_s)
    c_num, c_den = _controller_in_w(controller, controller.sample_time_s, "tustin")
    shift = sampled_plant(plant, controller.sample_time_s).lag + computation_delay
    if shift > MAX_DELAY_SAMPLES:
        raise InfeasibleDesign(
            f"the measurement and computation delays are {shift} samples of {controller.sample_time_s:g} s: the "
            f"margins of the sampled loop are computed exactly up to {MAX_DELAY_SAMPLES} samples of delay, where "
            "its polynomials in w stay within floating point; give a longer sample time"
        )
    delay_num, delay_den = np.poly(np.ones(shift)), np.poly(-np.ones(shift))  # ((1 - w)/(1 + w))^shift
    delay_num = delay_num * (-1.0) ** shift
    return (np.polymul(np.polymul(c_num, plant_num), delay_num), np.polymul(np.polymul(c_den, plant_den), delay_den))


def loop_in_z(
    plant: DrivePlant,
    controller: SampledController,
    computation_delay: int,
    omega: Sequence[float] | np.ndarray | float,
) -> np.ndarray:
    """L(e^(j w T)) evaluated directly: the plant by solving (zI - Phi) x = Gamma, C_y by Tustin."""
    T = controller.sample_time_s
    model = sampled_plant(plant, T)
    z = np.exp(1j * np.atleast_1d(np.asarray(omega, dtype=float)) * T)
    n = model.phi.shape[0]
    states = np.linalg.solve(
        z[:, None, None] * np.eye(n) - model.phi, np.broadcast_to(model.gamma[:, :1], (z.size, n, 1))
    )
    measured = states[:, :, 0] @ model.c_p + model.d_p[0]
    s = 2.0 / T * (z - 1.0) / (z + 1.0)
    c = controller
    feedback = (c.Kd * s**2 + c.Kp * s + c.Ki) / (s * (c.Td * s + 1.0))
    loop: np.ndarray = feedback * measured * z ** (-(model.lag + computation_delay))
    return loop


def _checked_margins(plant: DrivePlant, controller: SampledController, computation_delay: int) -> Margins:
    """margins.checked_sampled_margins of the loop in w, checked against loop_in_z to _CHECK."""
    from ..numerics.margins import checked_sampled_margins

    T = controller.sample_time_s
    num, den = loop_in_w(plant, controller, computation_delay)

    def refusal(error: float) -> str:
        return (
            f"the margins of the loop sampled every {T:g} s on the drive as built leave floating point: "
            f"the loop in w and in z differ by {error:.2g} (relative); a sample time nearer the loop's "
            "time scale keeps them"
        )

    return checked_sampled_margins(
        num, den, T, lambda w: loop_in_z(plant, controller, computation_delay, w), lambda w: _CHECK, refusal
    )


def _delay_margin(margins: Margins) -> float | None:
    """min over the |L| = 1 crossings of PM_i / w_i (PM_i taken in [0, 360) deg), s; None without crossings."""
    pairs = [
        (pm, w)
        for pm, w in zip(margins.phase_margins_deg, margins.gain_crossings_rad_s)
        if pm is not None and w is not None and w > 0
    ]
    if not pairs:
        return None
    return min(math.radians(pm % 360.0) / w for pm, w in pairs)


def sampled_actual(
    plant: DrivePlant,
    controller: SampledController,
    computation_delay: int,
    load_torque: float,
    runs: Literal["matrix", "exported"] = "matrix",
) -> SampledActual:
    """The sampled loop on the drive as built, linear (module docstring). `runs`: the step and the load
    step by the matrix of the loop (sampled_simulation.linear_runs, its columns steps of the exported
    controller), or by the exported controller run sample by sample ("exported", simulate_sampled):
    the same linear loop, to round-off; the matrix is several times faster."""
    from .as_built_response import sampled_disturbance_metrics, sampled_step_metrics

    linear = SampledController(controller.sample_time_s, controller.Ki, controller.Kp, controller.Kd, controller.Td)
    T = controller.sample_time_s
    loop = linear_loop(plant, linear, computation_delay)
    largest = float(np.max(np.abs(np.linalg.eigvals(loop.matrix))))
    stable = largest < 1.0
    margins = _checked_margins(plant, linear, computation_delay)
    warnings = []
    if margins.stable != stable:
        warnings.append(
            f"the sampled loop on the drive as built is on the stability boundary: its largest pole "
            f"has |z| = {largest!r}, and the Routh test of the loop in w disagrees; it is treated as "
            "unstable"
        )
        stable = False
    if not stable:
        return SampledActual(
            T, computation_delay, False, largest, None, None, None, None, None, load_torque, tuple(warnings)
        )
    count = int(min(max(12.0 / -math.log(largest), 200), _MAX_SAMPLES)) if largest > 0 else 200
    if runs == "matrix":
        step, load = linear_runs(plant, linear, loop, ((1.0, 0.0), (0.0, load_torque)), count)
    else:
        step, load = (
            simulate_sampled(
                plant,
                linear,
                reference=reference,
                load_torque=torque,
                load_at_s=0.0,
                duration_s=(count - 1) * T,
                computation_delay=computation_delay,
            )
            for reference, torque in ((1.0, 0.0), (0.0, load_torque))
        )
    metrics = {
        name: sampled_step_metrics(step.t, speed, 1.0)
        for name, speed in (("load", step.load_speed), ("drive", step.motor_speed))
    }
    disturbance = {
        name: sampled_disturbance_metrics(load.t, speed)
        for name, speed in (("load", load.load_speed), ("drive", load.motor_speed))
    }
    return SampledActual(
        T,
        computation_delay,
        True,
        largest,
        margins,
        _delay_margin(margins),
        metrics["load"],
        metrics["drive"],
        disturbance,
        load_torque,
        tuple(warnings),
        # the held command moves the lag's output monotonically within a sample: its peak is at one
        float(np.max(np.abs(load.motor_torque))),
    )


def sampled_actual_checks(actual: SampledActual, requirements: Requirements, output: str) -> list[Check]:
    """The requirements on the sampled loop: overshoot and settling of `output`, the margins; an unstable
    loop (no margins or metrics) misses each."""
    from .assessment import requirement_checks

    m, metrics = actual.margins, getattr(actual, output)
    return requirement_checks(
        requirements,
        metrics.overshoot_pct if metrics else None,
        metrics.settling_time_s if metrics else None,
        m.phase_margin_deg if m else None,
        m.gain_margin if m else None,
        m.ms if m else None,
        m.mt if m else None,
    )
