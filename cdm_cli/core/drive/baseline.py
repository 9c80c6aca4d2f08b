"""The comparison: the bandwidth-tuned 2DOF PI speed controller on the same drive.

The control law (as in motulator's SpeedController) is
    T = kt r - kp w_m + ki int (r - w_m),   kp = 2 alpha J,  ki = alpha^2 J,  kt = alpha J,
with J = Jm + Jl. On a rigid inertia J this places a double pole at -alpha and
the reference response is alpha/(s + alpha). On the two-mass drive the
resonance limits alpha; here alpha is chosen for the fastest 2 % settling of
the load speed after a reference step, on the plant as built (damping, lag,
delay) and without the torque limit, so that the choice does not depend on
the size of the step. Settling time is not smooth in alpha (the last exit from
the band jumps from one oscillation to the next), so alpha is scanned on a
geometric grid over the stable range and the best point is refined twice on
finer grids between its neighbours. With a delay the scan simulates on a
step of 1/100 of the resonance period (a whole fraction of the delay); the
chosen alpha's figures are then computed on the normal step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleDesign
from .as_built import DrivePlant
from .as_built_loop import SpeedController, actual_margins
from .as_built_response import reference_responses

_SCAN_POINTS = 16
_REFINE_POINTS = 7


@dataclass(frozen=True)
class PiBaseline:
    alpha: float  # rad/s
    kp: float
    ki: float
    kt: float
    controller: SpeedController
    chosen: str  # "given" or "fastest load settling"
    scanned: int  # how many alpha values were evaluated


def pi_controller(plant: DrivePlant, alpha: float) -> SpeedController:
    """The 2DOF PI of the module docstring as a SpeedController (kr = kt)."""
    J = plant.Jm + plant.Jl
    return SpeedController(ki=alpha**2 * J, kp=2 * alpha * J, kr=alpha * J)


def _baseline(plant: DrivePlant, alpha: float, chosen: str, scanned: int) -> PiBaseline:
    ctrl = pi_controller(plant, alpha)
    return PiBaseline(alpha, ctrl.kp, ctrl.ki, ctrl.kr, ctrl, chosen, scanned)


def given_alpha(plant: DrivePlant, alpha: float) -> PiBaseline:
    return _baseline(plant, alpha, "given", 0)


def scan_step(plant: DrivePlant) -> float | None:
    """The simulation step of the scan: 1/100 of the resonance period, a whole fraction of the delay."""
    if plant.delay_s == 0:
        return None
    omega_r = math.sqrt(plant.Ks * (1.0 / plant.Jm + 1.0 / plant.Jl))
    return plant.delay_s / max(1, math.ceil(plant.delay_s / (2 * math.pi / omega_r / 100)))


def load_settling(plant: DrivePlant, alpha: float, step: float | None = None) -> float:
    """2 % settling time of the load speed with the PI of bandwidth alpha; inf when unstable."""
    ctrl = pi_controller(plant, alpha)
    if not actual_margins(plant, ctrl).stable:
        return math.inf
    metrics, _, _ = reference_responses(plant, ctrl, step)
    load = metrics["load"]
    return math.inf if load is None else float(load.settling_time_s)


def fastest_alpha(plant: DrivePlant) -> PiBaseline:
    """The alpha of the fastest 2 % load settling (module docstring)."""
    omega_a = math.sqrt(plant.Ks / plant.Jl)
    omega_r = math.sqrt(plant.Ks * (1.0 / plant.Jm + 1.0 / plant.Jl))
    grid = np.geomspace(omega_a / 20.0, 4.0 * omega_r, _SCAN_POINTS)
    values = {}
    step = scan_step(plant)

    def settle(alpha: float) -> float:
        if alpha not in values:
            values[alpha] = load_settling(plant, alpha, step)
        return values[alpha]

    scores = [settle(float(a)) for a in grid]
    best = int(np.argmin(scores))
    if not math.isfinite(scores[best]):
        raise InfeasibleDesign("no bandwidth alpha gives a stable PI loop on this drive")
    points = grid
    for _ in range(2):
        lo, hi = points[max(best - 1, 0)], points[min(best + 1, points.size - 1)]
        points = np.geomspace(lo, hi, _REFINE_POINTS)
        scores = [settle(float(a)) for a in points]
        best = int(np.argmin(scores))
    return _baseline(plant, float(points[best]), "fastest load settling", len(values))
