"""The stability test `cdm vary` runs on all the varied drives at once
(core.drive.as_built_response.actual_stability) against the one `cdm design` runs on each
(actual_margins(...).stable: the Hurwitz test of the delay-free loop, or the Nyquist count
with a delay), and the refusal of gains that leave floating point when normalized."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cdm_cli.api._shared import design_of
from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.as_built_loop import SpeedController, actual_margins
from cdm_cli.core.drive.as_built_response import actual_stability, normalize
from cdm_cli.errors import InfeasibleDesign
from cdm_cli.spec import load_design_spec

SPECS = __import__("pathlib").Path(__file__).resolve().parents[3] / "specs"


@pytest.mark.parametrize(
    "losses",
    [{}, {"cs": 0.05, "torque_lag_s": 5e-4}, {"cs": 0.05, "delay_s": 2e-4}],
    ids=["ideal", "damped-lag", "delay"],
)
def test_batched_stability_is_the_one_of_each_loop(losses):
    spec = load_design_spec(SPECS / "benchmark-drive.yaml")
    design, _ = design_of(spec)
    controller = SpeedController.from_gains(design.physical_gains)
    base = dataclasses.replace(spec.to_drive(), **losses)
    factors = np.geomspace(0.05, 20.0, 9)
    plants = [dataclasses.replace(base, Jl=base.Jl * a, Ks=base.Ks * b) for a in factors for b in factors]
    batched = actual_stability(plants, controller)
    alone = [actual_margins(*normalize(p, controller)[:2]).stable for p in plants]
    assert batched == alone
    assert any(alone) and not all(alone)  # the grid crosses the stability boundary


def test_gains_that_leave_floating_point_when_normalized_are_refused():
    """Normalized time is w_a t: a Td of 1e308 s with w_a = 10 rad/s is inf, and a Ki of 1e-300
    over the torque unit Jm w_a / q = 2e301 underflows to 0. Both are refused (exit 3), never
    simulated with Td = inf or without the integrator."""
    plant = DrivePlant(Jm=1e300, Jl=1e298, Ks=1e300)
    for controller in (
        SpeedController(ki=1.0, kp=1.0, kd=1.0, Td=1e308),
        SpeedController(ki=1e-300, kp=1.0, kd=1.0, Td=1.0),
    ):
        with pytest.raises(InfeasibleDesign, match="leave floating point in the normalized units"):
            normalize(plant, controller)
