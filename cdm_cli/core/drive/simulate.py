"""Time simulation of a speed controller on the drive as built: delay, torque lag, torque limit.

Method. The rational part (mechanics of core.drive.as_built, torque lag, controller of
core.drive.as_built_loop.SpeedController) is discretized exactly on a fixed step h by the
matrix exponential; the measurement delay T_m is a whole number N of steps.
Within a step:
  * the reference and the load torque are constant (steps land on the grid: a
    load step at t_L starts at the sample nearest t_L);
  * the delayed measurement y(t) = w_m(t - T_m) is the straight line between
    the two samples of w_m taken N steps earlier (first-order hold). This is
    the only approximation of the linear loop; its error is O(h^2), and the
    tests show that halving h changes the trace by a quarter as much;
  * with T_m = 0 the feedback is inside the exponential and the trace is the
    exact response at the samples;
  * the torque limit: the motor torque (the torque-loop output, or the
    command itself without a lag) saturates at +-T_max. Whether it saturates
    is decided at the start of each step and held over it, so a switching
    instant is resolved to one step (first order in h).
Anti-windup by clamping (conditional integration): while the torque is
saturated and the control error would drive it further into the limit
(sign(r - y) = sign of the saturated torque), the integrator stops. Clamping
needs no tuning constant, unlike back-calculation, and it keeps the
integrator at the value it had when the limit was reached.

The states are (w_m, w_l, theta, [torque-loop output], integral of r - y,
[controller filter state w with Td w' = -w + ki xi + kr r - (kp - kd/Td) y]),
and u = w - (kd/Td) y for Td > 0, u = ki xi + kr r - kp y for Td = 0 (which
needs kd = 0: a pure derivative of a measured speed is not simulated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ...errors import InfeasibleDesign
from .as_built import DrivePlant
from ..numerics.linalg import expm
from .as_built_loop import SpeedController

_MAX_STEPS = 5_000_000


_FULL_PRECISION = np.finfo(float).tiny / np.finfo(float).eps  # 1e-292: above it, an ulp is relative


@dataclass(frozen=True)
class Scenario:
    """What happens: a reference step at t = 0, a load-torque step at load_at_s, a torque limit."""

    reference: float = 1.0
    load_torque: float = 0.0
    load_at_s: float = 0.0
    torque_max: Optional[float] = None
    anti_windup: bool = True


@dataclass(frozen=True)
class Trace:
    """Samples at t = k h; speeds in rad/s, torques in N m (model units for a normalized plant)."""

    t: np.ndarray
    reference: np.ndarray
    motor_speed: np.ndarray
    load_speed: np.ndarray
    motor_torque: np.ndarray
    shaft_torque: np.ndarray
    load_torque: np.ndarray
    saturated: np.ndarray  # bool per sample
    step_s: float
    load_at_s: float  # the grid instant the load step starts


def _model(plant: DrivePlant, ctrl: SpeedController, saturated: int, frozen: bool):
    """Continuous (A, B_zoh, B_y, v-row) of one mode; inputs r, T_L, T_sat (ZOH) and y (FOH).

    v = c_v x + d_r r + d_y y is the unsaturated motor torque (torque-loop output, or u).
    """
    lag = plant.torque_lag_s > 0
    filtered = ctrl.Td > 0
    if not filtered and ctrl.kd != 0:
        raise InfeasibleDesign("the controller has a pure derivative of the measured speed (Td = 0, Kd != 0: "
                               "I-PD); its time response is not simulated; use the m-ipd or ip controller")
    n = 4 + lag + filtered
    i_lag, i_int = 3, 3 + lag
    i_w = i_int + 1
    A, Bz, By = np.zeros((n, n)), np.zeros((n, 3)), np.zeros(n)
    # controller output u = cu x + du_r r + du_y y
    cu, du_r, du_y = np.zeros(n), 0.0, 0.0
    if filtered:
        cu[i_w], du_y = 1.0, -ctrl.kd / ctrl.Td
        A[i_w, i_int] = ctrl.ki / ctrl.Td
        A[i_w, i_w] = -1.0 / ctrl.Td
        Bz[i_w, 0] = ctrl.kr / ctrl.Td
        By[i_w] = -(ctrl.kp - ctrl.kd / ctrl.Td) / ctrl.Td
    else:
        cu[i_int], du_r, du_y = ctrl.ki, ctrl.kr, -ctrl.kp
    if lag:
        T = plant.torque_lag_s
        A[i_lag] += cu / T
        A[i_lag, i_lag] -= 1.0 / T
        Bz[i_lag, 0] += du_r / T
        By[i_lag] += du_y / T
        cv, dv_r, dv_y = np.eye(n)[i_lag], 0.0, 0.0
    else:
        cv, dv_r, dv_y = cu, du_r, du_y
    Jm, Jl, Ks, cs, bl = plant.Jm, plant.Jl, plant.Ks, plant.cs, plant.bl
    A[0, :3] += [-cs / Jm, cs / Jm, -Ks / Jm]
    A[1, :3] += [cs / Jl, -(cs + bl) / Jl, Ks / Jl]
    A[2, :2] += [1.0, -1.0]
    Bz[1, 1] = -1.0 / Jl
    if saturated:
        Bz[0, 2] = 1.0 / Jm
    else:
        A[0] += cv / Jm
        Bz[0, 0] += dv_r / Jm
        By[0] += dv_y / Jm
    if not frozen:
        Bz[i_int, 0] = 1.0
        By[i_int] = -1.0
    return A, Bz, By, (cv, dv_r, dv_y)


def _discretize(A, Bz, By, h: float, feedback: bool):
    """One matrix [Phi, Gamma_zoh, G0 - G1, G1] with x+ = Phi x + Gz v + G0 y_k + G1 (y_k+1 - y_k).

    Van Loan: expm([[A, B, 0], [0, 0, I], [0, 0, 0]] h) holds Phi, int_0^h e^{As} ds B and
    int_0^h e^{As} (h - s) ds B; the first-order-hold terms are G0 = the second, G1 = the third / h.
    With feedback (no delay) y = w_m is inside A and the y columns vanish.
    """
    n = A.shape[0]
    if feedback:
        A = A.copy()
        A[:, 0] += By
        By = np.zeros(n)
    B = np.column_stack((Bz, By))
    m = B.shape[1]
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n], big[:n, n:n + m] = A * h, B * h
    big[n:n + m, n + m:] = np.eye(m) * h
    E = expm(big)
    phi, g0, g1 = E[:n, :n], E[:n, n:n + m], E[:n, n + m:] / h
    gz, g0y, g1y = g0[:, :3], g0[:, 3], g1[:, 3]
    return np.column_stack((phi, gz, g0y - g1y, g1y))


def _torque_row(cv: np.ndarray, matrix: np.ndarray, n: int, dv_r: float, dv_y: float) -> np.ndarray:
    """v_(k+1) = c_v x_(k+1) + d_r r + d_y y_(k+1) as a row acting on (x_k, r, T_L, T_sat, y_k, y_(k+1))."""
    row = cv @ matrix
    row[n] += dv_r
    row[n + 4] += dv_y
    return row


def default_step(plant: DrivePlant) -> float:
    """1/400 of the resonance period, shortened to a whole fraction of the delay (at least 4 steps)."""
    omega_r = math.sqrt(plant.Ks * (1.0 / plant.Jm + 1.0 / plant.Jl))
    h = 2 * math.pi / omega_r / 400
    if plant.delay_s > 0:
        h = plant.delay_s / max(4, math.ceil(plant.delay_s / h))
    return h


def delay_steps(delay: float, h: float) -> int:
    """The delay as a whole number of steps; ValueError when it is not one (to 1e-6)."""
    n = round(delay / h)
    if abs(n * h - delay) > 1e-6 * max(delay, h):
        raise ValueError(f"the delay {delay:g} s is not a whole number of steps of {h:g} s")
    return int(n)


def simulate(plant: DrivePlant, ctrl: SpeedController, scenario: Scenario, duration: float,
             step: Optional[float] = None) -> Trace:
    """The closed loop from rest over [0, duration] on the grid t = k h (module docstring)."""
    h = default_step(plant) if step is None else float(step)
    steps = int(math.ceil(duration / h - 1e-9))
    if steps > _MAX_STEPS:
        raise InfeasibleDesign(f"{steps} steps of {h:g} s exceed the limit of {_MAX_STEPS}; use a longer step")
    N = delay_steps(plant.delay_s, h) if plant.delay_s > 0 else 0
    feedback = N == 0
    limit = scenario.torque_max
    modes = {}
    mode_keys = [(0, False)] if limit is None else [(0, False), (1, False), (-1, False)]
    if limit is not None and scenario.anti_windup:
        mode_keys += [(1, True), (-1, True)]
    for key in mode_keys:
        A, Bz, By, row = _model(plant, ctrl, key[0], key[1])
        modes[key] = _discretize(A, Bz, By, h, feedback)
    cv, dv_r, dv_y = row
    n = A.shape[0]
    # One product per step: rows 0..n-1 give x_(k+1); row n the unsaturated torque v_(k+1)
    # = c_v x_(k+1) + d_r r + d_y y_(k+1), from buf = (x_k, r, T_L, T_sat, y_k, y_(k+1)).
    if feedback:
        cv = cv.copy()
        cv[0] += dv_y  # y = w_m inside the loop
    for key, matrix in modes.items():
        modes[key] = np.vstack((matrix, _torque_row(cv, matrix, n, dv_r, 0.0 if feedback else dv_y)))

    load_index = int(round(scenario.load_at_s / h))
    r = scenario.reference
    state = np.zeros((steps + 1, n))
    torque = np.zeros(steps + 1)
    sat = np.zeros(steps + 1, bool)
    buf = np.zeros(n + 5)
    buf[n] = r
    wm = state[:, 0]
    linear = modes[(0, False)]
    v = dv_r * r
    for k in range(steps + 1):
        y = 0.0 if feedback or k < N else wm[k - N]  # the FOH input (unused with feedback)
        if limit is not None and abs(v) > limit:
            side = 1 if v > 0 else -1
            measured = wm[k] if feedback else y
            matrix = modes[(side, scenario.anti_windup and (r - measured) * side > 0)]
            torque[k], sat[k] = side * limit, True
        else:
            matrix = linear
            torque[k] = v
        if k == steps:
            break
        buf[n + 1] = scenario.load_torque if k >= load_index else 0.0
        buf[n + 2] = torque[k]
        buf[n + 3] = y
        buf[n + 4] = 0.0 if feedback or k + 1 < N else wm[k + 1 - N]
        result = matrix @ buf
        buf[:n] = state[k + 1] = result[:n]
        v = result[n]
    t = np.arange(steps + 1) * h
    with np.errstate(over="ignore", invalid="ignore"):
        shaft = plant.Ks * state[:, 2] + plant.cs * (state[:, 0] - state[:, 1])
    if not (np.isfinite(state).all() and np.isfinite(torque).all() and np.isfinite(shaft).all()):
        # A reference or load torque near 1e308 takes the states past double precision.
        raise InfeasibleDesign("the simulation leaves floating point: its speeds or torques overflow; "
                               "give a smaller reference or load torque")
    peaks = np.max(np.abs(np.column_stack((state, torque))), axis=0)
    if np.any((peaks > 0) & (peaks < _FULL_PRECISION)):
        # Subnormal samples have fewer than 53 bits: a reference of 1e-320 had given a 6 % overshoot.
        cause = "torque limit" if sat.any() else "reference or load torque"
        raise InfeasibleDesign("the simulation leaves floating point: its speeds or torques are below "
                               f"{_FULL_PRECISION:.0e}, where doubles lose their precision; give a larger {cause}")
    load = np.where(np.arange(steps + 1) >= load_index, scenario.load_torque, 0.0)
    return Trace(t=t, reference=np.full(steps + 1, r), motor_speed=state[:, 0], load_speed=state[:, 1],
                 motor_torque=torque, shaft_torque=shaft, load_torque=load, saturated=sat,
                 step_s=h, load_at_s=load_index * h)
