"""The python-control objects of the reports' ``to_control()``: the ideal and the sampled
two-mass loop, the two-parameter loop of [001]_ and the drive as built. numpy and python-control
are imported inside the functions.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    import numpy as np
    from control import TransferFunction

    from ..core.drive.as_built import DrivePlant
    from ..core.drive.as_built_loop import SpeedController
    from ..core.drive.discrete import SampledDesign
    from ..core.drive.twomass import MipdGains, TwoMassPlant


# -- python-control objects ---------------------------------------------------------
def _polynomial(values: Sequence[float] | np.ndarray) -> np.ndarray:
    """A float array without leading zeros (a zero polynomial stays [0])."""
    import numpy as np

    trimmed = np.trim_zeros(np.asarray(values, dtype=float), "f")
    polynomial: np.ndarray = trimmed if trimmed.size else np.zeros(1)
    return polynomial


def _tf(
    numerator: Sequence[float] | np.ndarray, denominator: Sequence[float] | np.ndarray, name: str
) -> TransferFunction:
    import control

    return control.tf(_polynomial(numerator), _polynomial(denominator), name=name)


def _two_mass_plant(plant: TwoMassPlant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Numerators to the motor and the load speed over the common denominator, from the torque:
    (s^2 + w_a^2) and w_a^2 over Jm s (s^2 + w_r^2), as (9), with w_a and w_r of (10)."""
    import numpy as np

    wa2, wr2 = float(plant.omega_a) ** 2, float(plant.omega_r) ** 2
    return np.array([1.0, 0.0, wa2]), np.array([wa2]), plant.Jm * np.array([1.0, 0.0, wr2, 0.0])


def _two_mass_systems(plant: TwoMassPlant, gains: MipdGains) -> dict[str, TransferFunction]:
    """The two-mass loop in the plant's own units, from the physical gains.

    Plant (9): P = (s^2 + w_a^2) / (Jm s (s^2 + w_r^2)), torque to motor speed.
    Controller (feedback part): C = (Kd s^2 + Kp s + Ki) / (s (Td s + 1)); the
    reference enters as Ki / (s (Td s + 1)), so that, with the characteristic
    polynomial N + D of L = C P = N/D, the reference reaches the motor speed as
    Ki (s^2 + w_a^2) / (N + D) and the load speed as Ki w_a^2 / (N + D).
    """
    import numpy as np

    plant_num, load_num, plant_den = _two_mass_plant(plant)
    controller_num = _polynomial([gains.Kd, gains.Kp, gains.Ki])
    controller_den = _polynomial(np.polymul([gains.Td, 1.0], [1.0, 0.0]))  # Td = 0: I-PD and IP
    numerator, denominator = np.polymul(controller_num, plant_num), np.polymul(controller_den, plant_den)
    closed = _polynomial(np.polyadd(denominator, numerator))
    return {
        "plant": _tf(plant_num, plant_den, "plant"),
        "controller": _tf(controller_num, controller_den, "controller"),
        "loop": _tf(numerator, denominator, "loop"),
        "load": _tf(gains.Ki * load_num, closed, "load"),
        "drive": _tf(gains.Ki * plant_num, closed, "drive"),
        "sensitivity": _tf(denominator, closed, "sensitivity"),
        "complementary": _tf(numerator, closed, "complementary"),
    }


def _sampled_systems(plant: TwoMassPlant, sampled: SampledDesign) -> dict[str, TransferFunction]:
    """The sampled two-mass loop: u[k] from C_r(z) r - C_y(z) w_m (one denominator a(z), as the
    report's difference equation), the plant (9) and its load speed under a zero-order hold.

    With P = nP/dP, load path nL/dP and C_y = bY/a, C_r = bR/a, the closed loop is
    a dP + bY nP; the reference reaches the motor speed as bR nP over it, the load as bR nL.
    """
    import control
    import numpy as np

    T = sampled.sample_time_s
    drive_num, load_num, den = _two_mass_plant(plant)
    held = {
        name: control.sample_system(control.tf(num, den), T, "zoh")
        for name, num in (("drive", drive_num), ("load", load_num))
    }
    n_p, d_p = (np.asarray(p[0][0], float) for p in (held["drive"].num, held["drive"].den))
    n_l = np.asarray(held["load"].num[0][0], float) / held["load"].den[0][0][0] * d_p[0]  # over the same dP
    a = np.asarray(sampled.denominator, float)
    b_y, b_r = np.asarray(sampled.feedback_numerator, float), np.asarray(sampled.reference_numerator, float)
    numerator, denominator = np.polymul(b_y, n_p), np.polymul(a, d_p)
    closed = _polynomial(np.polyadd(denominator, numerator))

    def tf(num: np.ndarray, den: np.ndarray, name: str) -> TransferFunction:
        return control.tf(_polynomial(num), _polynomial(den), T, name=name)

    return {
        "plant": tf(n_p, d_p, "plant"),
        "controller": tf(b_y, a, "controller"),
        "loop": tf(numerator, denominator, "loop"),
        "load": tf(np.polymul(b_r, n_l), closed, "load"),
        "drive": tf(np.polymul(b_r, n_p), closed, "drive"),
        "sensitivity": tf(denominator, closed, "sensitivity"),
        "complementary": tf(numerator, closed, "complementary"),
    }


def _loop_systems(
    bp: Sequence[float] | np.ndarray,
    ap: Sequence[float] | np.ndarray,
    bc: Sequence[float] | np.ndarray,
    ac: Sequence[float] | np.ndarray,
) -> dict[str, TransferFunction]:
    """The two-parameter loop of [001] Fig. 1: L = Bc Bp/(Ac Ap), P = Ac Ap + Bc Bp (1), y/r = Ba Bp/P (8)."""
    import numpy as np

    ac_ap, bc_bp = np.polymul(ac, ap), np.polymul(bc, bp)
    closed = _polynomial(np.polyadd(ac_ap, bc_bp))  # as core.general.loop.analyze_loop
    systems = {
        "plant": _tf(bp, ap, "plant"),
        "controller": _tf(bc, ac, "controller"),
        "loop": _tf(bc_bp, ac_ap, "loop"),
        "sensitivity": _tf(ac_ap, closed, "sensitivity"),
        "complementary": _tf(bc_bp, closed, "complementary"),
    }
    bp0 = float(np.asarray(bp, float)[-1])
    if bp0 != 0:  # the prefilter Ba = P(0)/Bp(0) gives zero steady-state error
        systems["reference"] = _tf(closed[-1] / bp0 * np.asarray(bp, float), closed, "reference")
    return systems


def _drive_plant(drive: DrivePlant) -> TransferFunction:
    """Torque command to motor speed of the drive as built (core.drive.as_built), its torque lag
    included and its measurement delay left out: N_d / (D (T s + 1))."""
    import numpy as np

    return _tf(drive.torque_numerators()["drive"], np.polymul(drive.denominator(), drive.torque_lag()), "plant")


def _drive_systems(drive: DrivePlant, controller: SpeedController) -> dict[str, TransferFunction]:
    """The delay-free loop of a speed controller on the drive as built (core.drive.as_built_loop): ``plant``
    N_d/(D lag), ``controller`` b_y/a, ``loop`` L, ``sensitivity``, ``complementary``, and
    ``load``, ``drive`` (reference to speed) over the characteristic polynomial Phi."""
    from ..core.drive.as_built_loop import closed_loop, loop_polynomials

    numerator, denominator = loop_polynomials(drive, controller)
    closed = closed_loop(drive, controller)
    phi = closed.characteristic
    return {
        "plant": _drive_plant(drive),
        "controller": _tf(controller.feedback_numerator(), controller.denominator(), "controller"),
        "loop": _tf(numerator, denominator, "loop"),
        "sensitivity": _tf(denominator, phi, "sensitivity"),
        "complementary": _tf(numerator, phi, "complementary"),
        "load": _tf(closed.reference["load"], phi, "load"),
        "drive": _tf(closed.reference["drive"], phi, "drive"),
    }
