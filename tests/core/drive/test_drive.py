"""The damped two-mass drive's transfer functions against a state-space model written here.

Reference: the mechanics in states x = (wm, wl, theta), written directly from
    Jm dwm/dt = Tm - Ks theta - cs (wm - wl),  Jl dwl/dt = Ks theta + cs (wm - wl) - bl wl - TL,
    dtheta/dt = wm - wl,
and G(jw) = C (jw I - A)^-1 B evaluated by a linear solve, with no polynomial algebra.
"""

import numpy as np
import pytest

from cdm_cli.core.drive.as_built import DrivePlant

# The two-inertia drive of the CDM literature (cdmtb's two-inertia sample): kg m^2, N m/rad.
JM, JL, KS = 4.016e-3, 2.921e-3, 39.21


def state_space_response(Jm, Jl, Ks, cs, bl, omega):
    A = np.array([[-cs / Jm, cs / Jm, -Ks / Jm], [cs / Jl, -(cs + bl) / Jl, Ks / Jl], [1.0, -1.0, 0.0]])
    B = np.array([[1.0 / Jm, 0.0], [0.0, -1.0 / Jl], [0.0, 0.0]])  # inputs Tm, TL
    return np.array([np.linalg.solve(1j * w * np.eye(3) - A, B)[:2] for w in omega])  # rows wm, wl


@pytest.mark.parametrize("cs, bl", [(0.0, 0.0), (0.05, 0.0), (0.05, 0.002), (0.3, 0.01)])
def test_transfer_functions_match_state_space(cs, bl):
    plant = DrivePlant(JM, JL, KS, cs=cs, bl=bl)
    omega = np.geomspace(1.0, 1e4, 57)
    reference = state_space_response(JM, JL, KS, cs, bl, omega)
    den = np.polyval(plant.denominator(), 1j * omega)
    for index, output in enumerate(("drive", "load")):
        torque = np.polyval(plant.torque_numerators()[output], 1j * omega) / den
        load = np.polyval(plant.load_torque_numerators()[output], 1j * omega) / den
        np.testing.assert_allclose(torque, reference[:, index, 0], rtol=1e-10)
        np.testing.assert_allclose(load, reference[:, index, 1], rtol=1e-10)


def test_lag_and_delay_multiply_the_mechanics():
    """|e^{-jwT}| = 1 with phase -wT, and the lag 1/(jwT + 1), by definition."""
    plant = DrivePlant(JM, JL, KS, cs=0.05, torque_lag_s=5e-4, delay_s=2e-4)
    omega = np.array([10.0, 100.0, 1000.0])
    bare = DrivePlant(JM, JL, KS, cs=0.05).frequency_response(omega)
    expected = bare / (1j * omega * 5e-4 + 1) * np.exp(-1j * omega * 2e-4)
    np.testing.assert_allclose(plant.frequency_response(omega), expected, rtol=1e-13)


def test_from_resonances_inverts_eq_10_and_12():
    """w_a = sqrt(Ks/Jl), w_r = sqrt(Ks (1/Jm + 1/Jl)) (10) computed forward, then inverted."""
    omega_a, omega_r = np.sqrt(KS / JL), np.sqrt(KS * (1 / JM + 1 / JL))
    for plant in (
        DrivePlant.from_resonances(omega_a, omega_r, Jm=JM),
        DrivePlant.from_resonances(omega_a, omega_r, J=JM + JL),
    ):
        np.testing.assert_allclose([plant.Jm, plant.Jl, plant.Ks], [JM, JL, KS], rtol=1e-12)


def test_ideal_plant_is_eq_9():
    """Undamped, wm/Tm = (s^2 + w_a^2) / (Jm s (s^2 + w_r^2)), eq. (9)."""
    plant = DrivePlant(JM, JL, KS)
    assert plant.ideal and not DrivePlant(JM, JL, KS, delay_s=1e-4).ideal
    omega = np.array([3.0, 80.0, 900.0])
    s = 1j * omega
    wa2, wr2 = KS / JL, KS * (1 / JM + 1 / JL)
    np.testing.assert_allclose(plant.frequency_response(omega), (s**2 + wa2) / (JM * s * (s**2 + wr2)), rtol=1e-12)
