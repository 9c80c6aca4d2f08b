"""The two builders of the loop agree: (35), the normalized ideal loop of paper 000
(twomass.loop_polynomials, one row of loop_polynomial_rows), and the loop of the drive as
built (realloop.loop_polynomials) with no damping, lag or delay, in physical units.
With s* = s / omega_a, L_physical(j w) = L_normalized(j w / omega_a)."""

from __future__ import annotations

import numpy as np
import pytest

from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.as_built_loop import SpeedController
from cdm_cli.core.drive.as_built_loop import loop_polynomials as drive_loop
from cdm_cli.core.drive.twomass import (
    TwoMassPlant,
    closed_loop_polynomial,
    closed_loop_rows,
    design_mipd,
    loop_polynomial_rows,
    loop_polynomials,
)

JM, JL, KS = 4.016e-3, 2.4e-3, 39.2  # the benchmark drive (specs/benchmark-drive.yaml)


def test_the_ideal_drive_as_built_has_the_loop_of_35():
    plant = TwoMassPlant(JM, JL, KS)
    design = design_mipd(plant)
    num, den = loop_polynomials(plant.q, design.gains)
    drive_num, drive_den = drive_loop(DrivePlant(JM, JL, KS), SpeedController.from_gains(design.physical_gains))
    w = np.geomspace(1.0, 1e4, 50)
    normalized = np.polyval(num, 1j * w / plant.omega_a) / np.polyval(den, 1j * w / plant.omega_a)
    physical = np.polyval(drive_num, 1j * w) / np.polyval(drive_den, 1j * w)
    assert np.max(np.abs(physical / normalized - 1.0)) < 1e-12


@pytest.mark.parametrize("q", [0.3, 0.6, 0.9])
def test_rows_are_the_loops_of_each_plant(q):
    """Row k of loop_polynomial_rows is (35) for plant k, expanded by hand here."""
    qs = np.array([0.3, 0.6, 0.9])
    designs = [design_mipd(TwoMassPlant.from_q(float(v))) for v in qs]
    gains = type(designs[0].gains)(
        *(np.array([getattr(d.gains, k) for d in designs]) for k in ("Kp", "Ki", "Kd", "Td"))
    )
    numerators, denominators = loop_polynomial_rows(qs, gains)
    k = int(np.nonzero(qs == q)[0][0])
    g = designs[k].gains
    assert np.array_equal(numerators[k], np.polymul([1.0, 0.0, 1.0], [g.Kd, g.Kp, g.Ki]))
    assert np.array_equal(denominators[k], np.polymul([q, 0.0, 1.0, 0.0], [g.Td, 1.0, 0.0]))
    assert np.array_equal(closed_loop_rows(qs, gains)[k], closed_loop_polynomial(q, g))
