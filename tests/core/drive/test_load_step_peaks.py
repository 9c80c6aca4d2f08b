"""The load-torque step peak of a sweep (`core.drive.sweep.load_step_peaks`), computed as one
family in scaled time, against the step response of the transfer function itself.

In normalized units the m-IPD loop gives w_l / T_L = -s M(s) / ((1 - q) P(s)),
M = q Td s^3 + (q + Kd) s^2 + ((1 - q) Td + Kp) s + 1 - q + Ki and P the characteristic
polynomial (19) built from the gains. The reference is scipy.signal.step of that transfer
function on a fine grid, refined by a bounded scalar maximization of |w_l| around the
largest sample.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal
from scipy.optimize import minimize_scalar

from cdm_cli.core.drive.sweep import load_step_peaks, sweep_mipd
from cdm_cli.core.drive.twomass import TwoMassPlant


def reference_peak(q: float, Kp: float, Ki: float, Kd: float, Td: float) -> float:
    P = [q * Td, q + Kd, Td + Kp, 1 + Kd + Ki, Kp, Ki]  # (19), highest power first
    M = [q * Td, q + Kd, (1 - q) * Td + Kp, 1 - q + Ki]
    system = signal.lti(-np.array(M + [0.0]) / (1 - q), P)  # -s M / ((1 - q) P)
    t = np.linspace(0.0, 200.0, 20_001)
    _, y = signal.step(system, T=t)
    k = int(np.argmax(np.abs(y)))
    lo, hi = t[max(k - 1, 0)], t[min(k + 1, t.size - 1)]

    def minus_abs(s: float) -> float:
        return -abs(signal.step(system, T=[0.0, s])[1][-1])

    best = minimize_scalar(minus_abs, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    return max(abs(y[k]), -best.fun)


@pytest.mark.parametrize("gamma", [(2.5, 2.0, 2.0, 2.0), (2.0, 2.0, 2.0, 2.0), (3.0, 2.5, 2.0, 2.0)])
def test_load_step_peaks_are_those_of_the_transfer_function(gamma):
    qs = np.array([0.3, 0.55, 0.8, 0.95])
    result = sweep_mipd(TwoMassPlant.from_q(qs), gamma)
    peaks = load_step_peaks(result)
    for i, q in enumerate(qs):
        if not (result.feasible[i] and result.stable[i]):
            assert np.isnan(peaks[i])
            continue
        gains = [float(getattr(result.gains, k)[i]) for k in ("Kp", "Ki", "Kd", "Td")]
        assert peaks[i] == pytest.approx(reference_peak(float(q), *gains), rel=1e-8)


def test_rows_without_a_stable_design_have_no_peak():
    # Below the q bound of (34) (0.25 for the nominal ratios) there is no design.
    result = sweep_mipd(TwoMassPlant.from_q(np.array([0.1, 0.5])), (2.5, 2.0, 2.0, 2.0))
    peaks = load_step_peaks(result)
    assert np.isnan(peaks[0]) and np.isfinite(peaks[1])
