"""The bandwidth-tuned PI baseline.

References: on a stiff shaft the drive is one inertia J, the PI places a double pole at
-alpha and kt = alpha J cancels one, so r -> w is alpha/(s + alpha): a 10-90 % rise of
ln(9)/alpha and a 2 % settling of ln(50)/alpha. The chosen alpha is checked against an
independent brute-force scan of the settling time.
"""

import math

import numpy as np
import pytest

from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.as_built_loop import closed_loop
from cdm_cli.core.drive.baseline import fastest_alpha, given_alpha, load_settling, pi_controller
from cdm_cli.core.response import step_metrics


@pytest.mark.parametrize("alpha", [5.0, 20.0, 80.0])
def test_rigid_drive_gives_a_first_order_response(alpha):
    plant = DrivePlant(4e-3, 3e-3, 1e9)  # w_r ~ 7.6e5 rad/s: rigid at these bandwidths
    loop = closed_loop(plant, pi_controller(plant, alpha))
    m = step_metrics(loop.reference["load"], loop.characteristic)
    assert m.rise_time_s == pytest.approx(math.log(9) / alpha, rel=1e-4)
    assert m.settling_time_s == pytest.approx(math.log(50) / alpha, rel=1e-4)
    assert m.overshoot_pct == pytest.approx(0.0, abs=1e-3)


def test_gains_follow_the_bandwidth_rule():
    plant = DrivePlant(4e-3, 3e-3, 40.0)
    b = given_alpha(plant, 30.0)
    J = 7e-3
    assert (b.kp, b.ki, b.kt) == pytest.approx((60 * J, 900 * J, 30 * J), rel=1e-15)
    assert b.controller.kd == 0 and b.controller.Td == 0


def test_fastest_alpha_beats_a_brute_force_scan():
    plant = DrivePlant.from_resonances(115.86, 152.27, Jm=4.016e-3, cs=0.05, torque_lag_s=5e-4)
    chosen = fastest_alpha(plant)
    best = load_settling(plant, chosen.alpha)
    wa = 115.86
    scan = [load_settling(plant, a) for a in np.geomspace(wa / 20, 4 * 152.27, 41)]
    assert best <= min(scan) * 1.0001
    assert chosen.chosen == "fastest load settling"
