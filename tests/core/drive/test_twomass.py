"""The m-IPD design of paper 000 against its own numbers and closed-form identities."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from cdm_cli.core.drive.twomass import (
    NOMINAL_GAMMA,
    TwoMassPlant,
    characteristic_coefficients,
    closed_loop_polynomial,
    design_mipd,
    output_numerators,
    q_lower_bound,
    tau_limits,
    tau_roots,
)
from cdm_cli.core.poly.ratios import characteristic_ratios, time_constant
from cdm_cli.core.response import StepResponse
from cdm_cli.errors import InfeasibleDesign


def test_paper_values_at_q_quarter():
    """Paper 000, Fig. 8/9(a) and the issue: q = 1/4 gives the double root tau1 = tau2 = 5 and
    Kp* = 0.9375, Ki* = 0.1875, Kd* = 0.6875, Td* = 0.9375 (exact binary fractions)."""
    design = design_mipd(TwoMassPlant.from_q(0.25))
    assert design.tau.tau1 == design.tau.tau2 == 5.0
    g = design.gains
    assert (g.Kp, g.Ki, g.Kd, g.Td) == pytest.approx((0.9375, 0.1875, 0.6875, 0.9375), rel=1e-15)


def test_tau_limits_of_the_nominal_assignment():
    """(30)-(31), corrected: tau = 5 sqrt(1 -+ sqrt(0.8)) = 1.6246 and 6.8819 for [2.5, 2, 2, 2]."""
    tau_min, tau_max = tau_limits(NOMINAL_GAMMA)
    assert tau_min == pytest.approx(5 * math.sqrt(1 - math.sqrt(0.8)), rel=1e-15)
    assert tau_max == pytest.approx(5 * math.sqrt(1 + math.sqrt(0.8)), rel=1e-15)
    assert round(tau_min, 4) == 1.6246 and round(tau_max, 4) == 6.8819


def test_bound_of_eq_34_is_a_quarter_for_the_nominal_assignment():
    assert q_lower_bound(NOMINAL_GAMMA) == 0.25
    with pytest.raises(InfeasibleDesign, match=r"q = 0.2499.*0.25"):
        design_mipd(TwoMassPlant.from_q(0.2499))


gamma_entry = st.floats(1.5, 4.0)


@settings(max_examples=200, deadline=None)
@given(st.tuples(gamma_entry, gamma_entry, gamma_entry, gamma_entry), st.floats(0.0, 1.0))
def test_closed_form_identities_of_32_and_29_31(gamma, u):
    """tau1^2 tau2^2 = q g4 g3^2 g2^3 g1^4 and tau1^2 + tau2^2 = q g4 g3^2 g2^2 g1^2 (Vieta on 32);
    tau_min^2 tau_max^2 = g1^3 g2^2 g3 (Vieta on the quadratic behind 29-31)."""
    g1, g2, g3, g4 = gamma
    bound = q_lower_bound(gamma)
    assume(bound < 0.999)
    q = bound + u * (0.999 - bound)
    tau1, tau2 = tau_roots(q, gamma)
    assert tau1**2 * tau2**2 == pytest.approx(q * g4 * g3**2 * g2**3 * g1**4, rel=1e-12)
    assert tau1**2 + tau2**2 == pytest.approx(q * g4 * g3**2 * g2**2 * g1**2, rel=1e-12)
    assume(4 / (g3 * g2**2 * g1) <= 1)
    tau_min, tau_max = tau_limits(gamma)
    assert (tau_min * tau_max) ** 2 == pytest.approx(g1**3 * g2**2 * g3, rel=1e-12)
    # a0 of (29) is positive strictly inside (tau_min, tau_max) and negative outside
    inside = math.sqrt(tau_min * tau_max)
    assert characteristic_coefficients(q, inside, gamma)[-1] > 0
    assert characteristic_coefficients(q, tau_max * 1.01, gamma)[-1] < 0


def _feasible_designs():
    @st.composite
    def build(draw):
        gamma = draw(st.tuples(gamma_entry, gamma_entry, gamma_entry, gamma_entry))
        bound = q_lower_bound(gamma)
        assume(bound < 0.98)
        q = draw(st.floats(bound, 0.98))
        try:
            return q, gamma, design_mipd(TwoMassPlant.from_q(q), gamma)
        except InfeasibleDesign:
            assume(False)

    return build()


@settings(max_examples=300, deadline=None)
@given(_feasible_designs())
def test_closed_loop_carries_the_assigned_ratios(case):
    """Rebuild (19) independently, by numpy's polynomial product of plant and controller."""
    q, gamma, design = case
    g = design.gains
    plant_den, plant_num = np.poly1d([q, 0, 1, 0]), np.poly1d([1, 0, 1])
    controller_den, controller_num = np.poly1d([g.Td, 1, 0]), np.poly1d([g.Kd, g.Kp, g.Ki])
    closed = (plant_den * controller_den + plant_num * controller_num).coeffs
    np.testing.assert_allclose(characteristic_ratios(closed), gamma, rtol=1e-9)
    assert time_constant(closed) == pytest.approx(design.tau.value, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(1e-4, 1.0),  # Jm
    st.floats(1e-3, 0.74),  # load share of the total inertia, keeps q above 1/4
    st.floats(1.0, 1e4),  # Ks
)
def test_physical_and_normalized_responses_agree_in_scaled_time(jm, share, ks):
    """The physical loop, built from P(s) of (9) and the physical gains (15)-(18), responds
    as the normalized one in t* = w_a t: y_phys(t) = y_norm(w_a t)."""
    jl = jm * share / (1 - share)
    plant = TwoMassPlant(jm, jl, ks)
    assume(plant.q >= 0.25)
    design = design_mipd(plant, NOMINAL_GAMMA)
    wa, wr, g = plant.omega_a, plant.omega_r, design.physical_gains
    closed = np.polyadd(
        np.polymul(jm * np.array([1.0, 0.0, wr**2, 0.0]), [g.Td, 1.0, 0.0]),
        np.polymul([1.0, 0.0, wa**2], [g.Kd, g.Kp, g.Ki]),
    )
    physical = {"load": [g.Ki * wa**2], "drive": g.Ki * np.array([1.0, 0.0, wa**2])}
    normalized_den = closed_loop_polynomial(plant.q, design.gains)
    t_star = np.linspace(0.0, 6 * design.tau.value, 40)
    for output, numerator in output_numerators(design.gains).items():
        y_norm = StepResponse(numerator, normalized_den)(t_star)
        y_phys = StepResponse(physical[output], closed)(t_star / wa)
        np.testing.assert_allclose(y_phys, y_norm, atol=1e-8)


def test_physical_gains_equal_normalized_for_the_normalized_model():
    design = design_mipd(TwoMassPlant.from_q(0.6))
    assert design.physical_gains.Kp == pytest.approx(design.gains.Kp, rel=1e-15)
    assert design.physical_gains.Kd == pytest.approx(design.gains.Kd, rel=1e-15)
    assert design.physical_gains.Ki == pytest.approx(design.gains.Ki, rel=1e-15)
    assert design.physical_gains.Td == pytest.approx(design.gains.Td, rel=1e-15)


def test_normalization_of_a_physical_plant():
    """(10), (12), (14): w_r / w_a = 1 / sqrt(q)."""
    plant = TwoMassPlant(Jm=4.016e-3, Jl=2.4e-3, Ks=39.2)
    assert plant.q == pytest.approx(4.016 / 6.416, rel=1e-15)
    assert plant.omega_a == pytest.approx(math.sqrt(39.2 / 2.4e-3), rel=1e-15)
    assert plant.omega_r / plant.omega_a == pytest.approx(1 / math.sqrt(plant.q), rel=1e-14)


def test_kd_turns_negative_for_large_q():
    """Paper 000, Fig. 14: Kd* is positive at q = 1/4 and large and negative for large q."""
    assert design_mipd(TwoMassPlant.from_q(0.25)).gains.Kd > 0
    assert design_mipd(TwoMassPlant.from_q(0.8)).gains.Kd < -0.5


def test_tau2_is_chosen_and_tau1_rejected_with_a_reason():
    design = design_mipd(TwoMassPlant.from_q(0.6))
    assert design.tau.chosen == "tau2"
    assert design.tau.tau1 > design.tau.tau_max
    assert "above tau_max" in design.tau.reason


def test_negligible_load_inertia_is_infeasible_not_a_crash():
    with pytest.raises(InfeasibleDesign, match="negligible"):
        design_mipd(TwoMassPlant(Jm=1.0, Jl=1e-200, Ks=1.0))
