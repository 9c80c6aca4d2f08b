"""Time simulation of a speed controller on the drive as built: delay, torque lag, torque limit.

Method. Between switching instants of the torque limit and of the anti-windup the loop
(mechanics of core.drive.as_built, torque lag, controller of
core.drive.as_built_loop.SpeedController) is linear, and its state
z = (x, r, T_L, 1, y, y', y'', y''') obeys z' = Z z with Z constant, so
z(t + s) = e^{Z s} z(t) exactly (the last entries make the inputs part of the state: r
and T_L are constant over a step, y is the delayed speed, a cubic in s over the step).
  * Samples at t = k h; the reference and the load torque are constant within a step
    (a load step at t_L starts at the sample nearest t_L).
  * The measurement delay T_m is a whole number N of steps; the delayed speed
    y(t) = w_m(t - T_m) over a step is a polynomial through the samples of w_m taken N
    steps earlier. With a torque limit it is the cubic Hermite through w_m and w_m' at both
    ends of that step, both exact on the run's trajectory (error h^4/384 max|w_m''''|; y
    and y' are continuous from step to step, so that the guards see no jump at a sample):
    the saturated runs converge to the delay equation as h^4 (tests/test_saturation.py).
    Without a limit it is the straight line between the two samples (first-order hold,
    error O(h^2)), as core.drive.as_built_rows computes it for many drives at once with
    _model and _discretize: their figures agree to rounding. With T_m = 0 the feedback
    y = w_m is inside Z and the samples are exact.
  * The steps run _BLOCK at a time: what a step hands to the next (x, r, T_L, 1 and the
    window of samples of w_m and w_m' that the delay still needs) moves by one matrix S
    per mode, so one product with S^1 .. S^_BLOCK gives a block of samples and the guards
    at all their ends; the first step where a guard may turn negative is run alone. A delay
    of more than _WINDOW_MAX steps, whose window would make S large, is held outside the
    state instead, and its steps run one at a time (_run_long_delay).
  * The torque limit acts on the torque command u, before the torque lag, as in a
    current-limited drive: the lag (the torque loop) receives sat(u), and its output,
    the motor torque, stays within the limit by itself. Without a lag the motor torque
    is sat(u).
  * Each mode (linear; saturated at +-T_max with the integrator running, frozen,
    sliding or tracking) has guards, linear functions of z that are >= 0 while the mode
    holds. When a guard turns negative within a step, its zero is located on the exact
    trajectory (the Taylor series of e^{Z s} z, a polynomial in s, to 1e-20 over
    pieces of norm ||Z|| s <= 1; Newton's method inside a bracket), the state is taken
    there, the mode is chosen again and the rest of the step is run in it. The
    saturated trajectory is therefore exact for the held delayed speed, like the linear one.
Anti-windup of the integrator xi' = r - y (``ANTI_WINDUPS``):
  * "clamp" (conditional integration): while saturated with sign(r - y) = sign of the
    limit, the integrator stops. Where its output u moves with the integral itself
    (no filter, Td = 0: the PI and IP controllers), stopping it would make u leave the
    limit at once and running it would bring u back: then u slides on the limit with
    the integral running at the rate that keeps u = +-T_max, xi' = (kp/ki) y'
    (Filippov's solution), until that rate leaves [0, r - y].
  * "back-calculation": while saturated, xi' = r - y + (sat(u) - u)/(ki T_t), so that
    the integral term tracks the realized torque with the time constant T_t
    (``tracking_time``: kt/ki for a controller with a reference gain kt, the PI
    baseline, as in motulator's PI; else the integral time kp/ki).
  * "none": the integrator always runs, to see the windup.

The states are (w_m, w_l, theta, [torque-loop output], integral of r - y,
[controller filter state w with Td w' = -w + ki xi + kr r - (kp - kd/Td) y]),
and u = w - (kd/Td) y for Td > 0, u = ki xi + kr r - kp y for Td = 0 (which
needs kd = 0: a pure derivative of a measured speed is not simulated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.linalg import expm
from .as_built import DrivePlant
from .as_built_loop import SpeedController

_MAX_STEPS = 5_000_000
ANTI_WINDUPS = ("clamp", "back-calculation", "none")

_FULL_PRECISION = np.finfo(float).tiny / np.finfo(float).eps  # 1e-292: above it, an ulp is relative
_INPUTS = 7  # z = (x, r, T_L, 1, y, y', y'', y''')
_R, _TL, _ONE, _Y, _Y1, _Y2, _Y3 = range(_INPUTS)
_CONSTANTS = 3  # r, T_L and 1: the inputs constant over a step
_BLOCK = 64  # steps run by one product where no guard turns negative
_WINDOW_MAX = 16  # steps of delay carried in the state; longer ones are held outside it, step by step
_TAYLOR_TERMS = 21  # with ||Z s|| <= 1 the remainder is below 1/21! = 2e-20
_TIE = 1e-9  # a guard within this share of the size of its terms is on its boundary
_EVENTS_PER_STEP = 64
_SLIDE_WITHIN = 1 / 8  # of a step: where the switchings onto the slide would end within it, it is taken


@dataclass(frozen=True)
class Scenario:
    """What happens: a reference step at t = 0, a load-torque step at load_at_s, a torque limit.

    anti_windup is one of ANTI_WINDUPS (True and False, as before, mean "clamp" and "none");
    tracking_time_s is back-calculation's T_t, None for the default (module docstring)."""

    reference: float = 1.0
    load_torque: float = 0.0
    load_at_s: float = 0.0
    torque_max: float | None = None
    anti_windup: str | bool = "clamp"
    tracking_time_s: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.anti_windup, bool):
            object.__setattr__(self, "anti_windup", "clamp" if self.anti_windup else "none")
        if self.anti_windup not in ANTI_WINDUPS:
            raise ValueError(f"anti_windup {self.anti_windup!r}: expected one of {', '.join(ANTI_WINDUPS)}")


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
    saturated: np.ndarray  # bool per sample: the torque command beyond the limit
    step_s: float
    load_at_s: float  # the grid instant the load step starts
    events: int  # switching instants located inside steps (0 for a sampled run)


def default_tracking_time(ctrl: SpeedController) -> float:
    """Back-calculation's T_t: kt/ki with a reference gain kt (the PI baseline), else kp/ki."""
    return (ctrl.kr if ctrl.kr > 0 else ctrl.kp) / ctrl.ki


@dataclass(frozen=True)
class _Layout:
    """Where things are in z, and the command u, the error e and the measurement y as rows on z."""

    n: int
    lag: int | None
    integral: int
    filtered: int | None
    u: np.ndarray
    e: np.ndarray
    y: np.ndarray
    feedback: bool


def _layout(plant: DrivePlant, ctrl: SpeedController, feedback: bool) -> _Layout:
    if ctrl.Td <= 0 and ctrl.kd != 0:
        raise InfeasibleDesign(
            "the controller has a pure derivative of the measured speed (Td = 0, Kd != 0: "
            "I-PD); its time response is not simulated; use the m-ipd or ip controller"
        )
    lag = 3 if plant.torque_lag_s > 0 else None
    integral = 3 + (lag is not None)
    filtered = integral + 1 if ctrl.Td > 0 else None
    n = integral + 1 + (filtered is not None)
    y = np.zeros(n + _INPUTS)
    y[0 if feedback else n + _Y] = 1.0
    u = np.zeros(n + _INPUTS)
    if filtered is not None:
        u[filtered] = 1.0
        u -= ctrl.kd / ctrl.Td * y
    else:
        u[integral], u[n + _R] = ctrl.ki, ctrl.kr
        u -= ctrl.kp * y
    e = -y
    e[n + _R] += 1.0
    return _Layout(n, lag, integral, filtered, u, e, y, feedback)


def _dynamics(
    plant: DrivePlant, ctrl: SpeedController, lay: _Layout, side: int, integ: str, limit: float, tracking: float
) -> np.ndarray:
    """Z of one mode: side 0 (linear) or +-1 (command at +-limit); integ on, frozen, slide or track."""
    n = lay.n
    Z = np.zeros((n + _INPUTS, n + _INPUTS))
    Z[n + _Y : n + _Y3, n + _Y1 : n + _Y3 + 1] = np.eye(3)  # y a cubic over the step: y''' constant
    command = lay.u.copy() if side == 0 else side * limit * np.eye(n + _INPUTS)[n + _ONE]
    if lay.lag is not None:
        Z[lay.lag] = command / plant.torque_lag_s
        Z[lay.lag, lay.lag] -= 1.0 / plant.torque_lag_s
        torque = np.eye(n + _INPUTS)[lay.lag]
    else:
        torque = command
    Jm, Jl, Ks, cs, bl = plant.Jm, plant.Jl, plant.Ks, plant.cs, plant.bl
    Z[0] = torque / Jm
    Z[0, :3] += [-cs / Jm, cs / Jm, -Ks / Jm]
    Z[1, :3] = [cs / Jl, -(cs + bl) / Jl, Ks / Jl]
    Z[1, n + _TL] = -1.0 / Jl
    Z[2, :2] = [1.0, -1.0]
    if integ in ("on", "track"):
        Z[lay.integral] = lay.e
    if integ == "track":  # xi' = e + (sat(u) - u)/(ki T_t)
        Z[lay.integral] += (command - lay.u) / (ctrl.ki * tracking)
    if lay.filtered is not None:
        i = lay.filtered
        Z[i, lay.integral] = ctrl.ki / ctrl.Td
        Z[i, i] = -1.0 / ctrl.Td
        Z[i, n + _R] += ctrl.kr / ctrl.Td
        Z[i] -= (ctrl.kp - ctrl.kd / ctrl.Td) / ctrl.Td * lay.y
    if lay.feedback:
        Z[:, 0] += Z[:, lay.n + _Y]  # y = w_m inside the loop
        Z[:, lay.n + _Y] = 0.0
    return Z


def _sliding(Z0: np.ndarray, u: np.ndarray, lay: _Layout) -> tuple[np.ndarray, np.ndarray, float]:
    """The sliding mode on u = +-limit from the frozen mode's Z0: (Z, u', b).

    The integral enters u's d-th derivative, d = 1 without the filter (u = ki xi + ...) and
    d = 2 with it (xi -> w -> u): u^(d) = a z + b xi'. The rate xi' = -a z / b keeps
    u^(d) = 0, so u stays on the limit once u (and u' for d = 2) are there."""
    rate = u @ Z0 if lay.filtered is not None else u
    b = float(rate[lay.integral])
    Z = Z0.copy()
    Z[lay.integral] = -(rate @ Z0) / b
    return Z, u @ Z0, b


ModeKey = tuple[int, str]  # (side of the limit: 1, -1 or 0 off it; the integrator: on, frozen, slide, track)


@dataclass
class _Mode:
    key: ModeKey
    Z: np.ndarray
    guards: np.ndarray  # rows on z, >= 0 while the mode holds
    outputs: np.ndarray  # rows on z: the shaft torque and the motor torque
    error: np.ndarray  # r - y as a row on z
    integral: int  # where the integral is in z
    ends: np.ndarray  # rows on z: the outputs, the guards and their rates
    surface: np.ndarray | None = None  # the sliding mode's u - side limit, 0 on it
    norm: float = 0.0  # ||Z||_1: the series is summed over pieces of norm * s <= 1
    gain: float = 0.0  # sliding: b of _sliding, how xi' enters u^(d)
    powers: np.ndarray | None = None  # _Carried's step S^j for j = 1.._BLOCK, stacked (built when first used)
    jumps: bool = False  # a guard reads y'' or y''', which jump at the samples with a delay
    step: np.ndarray | None = None  # e^{Z h}, for a long delay (built when first used)
    # sliding: the states that put z back on the surface, and the inverse of their columns
    onto: tuple[list[int], np.ndarray] | None = None


Modes = dict[ModeKey, _Mode]


def _modes(plant: DrivePlant, ctrl: SpeedController, lay: _Layout, scenario: Scenario) -> Modes:
    """The modes of the scenario's anti-windup, each with Z, its guards and its output rows."""
    limit = scenario.torque_max
    anti_windup = scenario.anti_windup
    assert isinstance(anti_windup, str)  # Scenario.__post_init__ names True and False
    keys: list[ModeKey]
    if limit is None:
        keys = [(0, "on")]
    else:
        integrators = {"clamp": ["on", "frozen"], "back-calculation": ["track"], "none": ["on"]}[anti_windup]
        if anti_windup == "clamp":
            integrators.insert(0, "slide")  # first: on the limit it is chosen before the modes it joins
        keys = [(side, i) for side in (1, -1) for i in integrators if i == "slide"] + [(0, "on")]
        keys += [(side, i) for side in (1, -1) for i in integrators if i != "slide"]
    tracking = scenario.tracking_time_s or default_tracking_time(ctrl)
    n, one = lay.n, np.eye(lay.n + _INPUTS)[lay.n + _ONE]
    modes: Modes = {}
    e, u = _feedback(lay.e, lay), _feedback(lay.u, lay)
    shaft = np.zeros(n + _INPUTS)
    shaft[:3] = [plant.cs, -plant.cs, plant.Ks]
    for side, integ in keys:
        Z = _dynamics(plant, ctrl, lay, side, "frozen" if integ == "slide" else integ, limit or 0.0, tracking)
        surface, b = None, 0.0
        if limit is None:
            guards = np.zeros((0, n + _INPUTS))
        elif side == 0:
            guards = np.array([limit * one - u, limit * one + u])
        elif integ == "slide":
            Z, rate_u, b = _sliding(Z, u, lay)
            rate = Z[lay.integral]
            guards = np.array([side * rate, side * (e - rate)])
            surface = np.array([side * u - limit * one] + ([rate_u] if lay.filtered is not None else []))
        else:
            rows = [side * u - limit * one]
            if anti_windup == "clamp":
                rows.append(side * e if integ == "frozen" else -side * e)
            guards = np.array(rows)
        torque = Z[0] * plant.Jm
        torque[:3] -= [-plant.cs, plant.cs, -plant.Ks]  # Jm w_m' + the shaft torque = the motor torque
        outputs = np.array([shaft, torque])
        norm = float(np.max(np.sum(np.abs(Z), axis=0)))
        ends = np.vstack((outputs, guards, guards @ Z))
        mode = _Mode((side, integ), Z, guards, outputs, e, lay.integral, ends, surface, norm, b)
        mode.jumps = bool(np.any(guards[:, n + _Y2 :]))
        if surface is not None:
            moved = [lay.integral] if lay.filtered is None else [lay.filtered, lay.integral]
            mode.onto = (moved, np.linalg.inv(surface[:, moved]))
        modes[(side, integ)] = mode
    return modes


@dataclass(frozen=True)
class _Carried:
    """What one step hands to the next: c = (x, r, T_L, 1, w_m at the window of samples
    t_(k-N-1) .. t_k, w_m' at them); z at the start of step k is start @ c, and z at its end
    is end @ c after it (the delayed speed's cubic of _hold, at s = 0 and at s = h)."""

    n: int
    window: int  # N + 2 samples of w_m and w_m', none without a delay
    start: np.ndarray
    end: np.ndarray

    @property
    def size(self) -> int:
        return self.n + _CONSTANTS + 2 * self.window

    @property
    def slopes(self) -> int:
        return self.n + _CONSTANTS + self.window  # where w_m' of the window starts


def _hold(h: float, hermite: bool, at_end: bool) -> np.ndarray:
    """(y, y', y'', y''') of the delayed speed over a step as rows on (f0, d0, f1, d1), w_m and
    w_m' at the ends of the step N steps earlier; at the step's start, or at its end.

    hermite: the cubic through both samples with both slopes (error <= h^4/384 max|w_m''''|,
    with its slope continuous from step to step); else the straight line (first-order hold)."""
    if not hermite:
        rows = np.zeros((4, 4))
        rows[0, 2 if at_end else 0] = 1.0
        rows[1] = [-1.0 / h, 0.0, 1.0 / h, 0.0]
        return rows
    a2 = np.array([-3.0, -2.0 * h, 3.0, -h]) / h**2  # y = f0 + d0 s + a2 s^2 + a3 s^3
    a3 = np.array([2.0, h, -2.0, h]) / h**3
    if at_end:
        return np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], 2 * a2 + 6 * a3 * h, 6 * a3])
    return np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], 2 * a2, 6 * a3])


def _carried(n: int, N: int, h: float, hermite: bool) -> _Carried:
    window = N + 2 if N else 0
    size = n + _CONSTANTS + 2 * window
    maps = []
    for at_end in (False, True):
        rows = np.zeros((n + _INPUTS, size))
        rows[: n + _CONSTANTS, : n + _CONSTANTS] = np.eye(n + _CONSTANTS)
        if window:
            first = 0 if at_end else 1  # samples N + 1 and N back after the step, N and N - 1 before it
            f, d = n + _CONSTANTS + first, n + _CONSTANTS + window + first
            rows[n + _Y : n + _Y3 + 1, [f, d, f + 1, d + 1]] = _hold(h, hermite, at_end)
        maps.append(rows)
    return _Carried(n, window, maps[0], maps[1])


def _powers_of(mode: _Mode, carried: _Carried, h: float) -> np.ndarray:
    """The step of c in mode, c -> S c, as its powers S^1 .. S^_BLOCK stacked in rows."""
    n, w, size = carried.n, carried.window, carried.size
    E = expm(mode.Z * h) @ carried.start
    S = np.zeros((size, size))
    S[:n] = E[:n]
    S[n : n + _CONSTANTS, n : n + _CONSTANTS] = np.eye(_CONSTANTS)
    if w:
        for base, newest in ((n + _CONSTANTS, E[0]), (carried.slopes, mode.Z[0] @ E)):
            S[base : base + w - 1, base + 1 : base + w] = np.eye(w - 1)  # the window moves on
            S[base + w - 1] = newest  # w_m and w_m' at the step's end
    powers = np.empty((_BLOCK, size, size))
    powers[0] = S
    for j in range(1, _BLOCK):
        powers[j] = S @ powers[j - 1]
    return powers.reshape(_BLOCK * size, size)


def _feedback(row: np.ndarray, lay: _Layout) -> np.ndarray:
    """A row on z with y = w_m folded in when the loop has no delay."""
    row = row.copy()
    if lay.feedback:
        row[0] += row[lay.n + _Y]
        row[lay.n + _Y] = 0.0
    return row


# -- the linear mode on a fixed step, as matrices (core.drive.as_built_rows runs many rows at once) --
def _model(
    plant: DrivePlant, ctrl: SpeedController, saturated: int, frozen: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, float, float]]:
    """Continuous (A, B_zoh, B_y, v-row) of one mode; inputs r, T_L, T_sat (ZOH) and y (FOH).

    v = c_v x + d_r r + d_y y is the unsaturated motor torque (torque-loop output, or u).
    """
    lag = plant.torque_lag_s > 0
    filtered = ctrl.Td > 0
    if not filtered and ctrl.kd != 0:
        raise InfeasibleDesign(
            "the controller has a pure derivative of the measured speed (Td = 0, Kd != 0: "
            "I-PD); its time response is not simulated; use the m-ipd or ip controller"
        )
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


def _discretize(A: np.ndarray, Bz: np.ndarray, By: np.ndarray, h: float | np.ndarray, feedback: bool) -> np.ndarray:
    """One matrix [Phi, Gamma_zoh, G0 - G1, G1] with x+ = Phi x + Gz v + G0 y_k + G1 (y_k+1 - y_k);
    or a stack of them: A (..., n, n), Bz (..., n, 3), By (..., n) and h (...), each as alone.

    Van Loan: expm([[A, B, 0], [0, 0, I], [0, 0, 0]] h) holds Phi, int_0^h e^{As} ds B and
    int_0^h e^{As} (h - s) ds B; the first-order-hold terms are G0 = the second, G1 = the third / h.
    With feedback (no delay) y = w_m is inside A and the y columns vanish.
    """
    n = A.shape[-1]
    step = np.asarray(h, dtype=float)[..., None, None]
    if feedback:
        A = A.copy()
        A[..., :, 0] += By
        By = np.zeros(By.shape)
    B = np.concatenate((Bz, By[..., None]), axis=-1)
    m = B.shape[-1]
    big = np.zeros(A.shape[:-2] + (n + 2 * m, n + 2 * m))
    big[..., :n, :n], big[..., :n, n : n + m] = A * step, B * step
    big[..., n : n + m, n + m :] = np.eye(m) * step
    E = expm(big)
    phi, g0, g1 = E[..., :n, :n], E[..., :n, n : n + m], E[..., :n, n + m :] / step
    gz, g0y, g1y = g0[..., :3], g0[..., 3:], g1[..., 3:]
    return np.concatenate((phi, gz, g0y - g1y, g1y), axis=-1)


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


def _classify(modes: Modes, z: np.ndarray, h: float, exclude: ModeKey | None = None) -> tuple[_Mode, np.ndarray]:
    """The mode whose guards hold at z: each >= 0, and one on its boundary moving inward.

    Sizes are those of the terms of each guard, so that the test does not depend on units.
    The sliding mode with the filter (d = 2) is taken on the limit where u' is small enough
    that the switching between the linear and the frozen mode would converge within h/8
    (the integral tracking on the limit; the cycles off and on it shorten as u' falls, but
    ever more slowly: taking the slide at h/64 instead takes some 8 times as many); z is then
    moved onto u' = 0 by the step of the integral that the switchings would have made,
    -u'/b (exact to first order in u')."""
    best, best_score = None, -math.inf
    for mode in modes.values():
        if mode.key == exclude:
            continue
        candidate = z
        if mode.surface is not None:
            on = _on_surface(mode, z, h)
            if on is None:
                continue
            candidate = on
        absz = np.abs(candidate)
        if not mode.guards.shape[0]:
            return mode, candidate
        g = mode.guards @ candidate
        size = np.abs(mode.guards) @ absz + _FULL_PRECISION
        rates = mode.guards @ (mode.Z @ candidate)
        rate_size = np.abs(mode.guards @ mode.Z) @ absz + _FULL_PRECISION
        tie = np.abs(g) <= _TIE * size
        if np.all(g >= -_TIE * size) and np.all(~tie | (rates >= -_TIE * rate_size)):
            return mode, candidate
        score = float(np.min(g / size))
        if score > best_score:
            best, best_score = mode, score
    return (best if best is not None else modes[(0, "on")]), z  # NaN guards: the run has overflowed


def _on_surface(mode: _Mode, z: np.ndarray, h: float) -> np.ndarray | None:
    """z on the sliding mode's surface (projected onto u' = 0 for d = 2), or None when off it."""
    surface = mode.surface
    assert surface is not None  # asked of sliding modes only
    absz = np.abs(z)
    offset = surface @ z
    if abs(offset[0]) > _TIE * (np.abs(surface[0]) @ absz):
        return None
    if offset.size == 1:
        return z
    error = float(mode.error @ z)
    if not abs(offset[1]) <= _SLIDE_WITHIN * h * abs(mode.gain * error):
        return None
    moved: np.ndarray = z.copy()
    moved[mode.integral] -= offset[1] / mode.gain
    return moved


_INVERSE_FACTORIALS = np.array([1.0 / math.factorial(k) for k in range(_TAYLOR_TERMS + 1)])
_SAMPLES = np.linspace(0.0, 1.0, 9)  # where guards are looked at within a piece, besides its end


def _series(mode: _Mode, z: np.ndarray) -> np.ndarray:
    """z(s) = sum_k s^k Z^k z / k!: its coefficients, one row per power of s."""
    terms = np.empty((_TAYLOR_TERMS + 1, z.size))
    terms[0] = z
    for k in range(_TAYLOR_TERMS):
        terms[k + 1] = mode.Z @ terms[k]
    scaled: np.ndarray = terms * _INVERSE_FACTORIALS[:, None]
    return scaled


def _powers(s: np.ndarray | float) -> np.ndarray:
    powers: np.ndarray = np.power.outer(np.atleast_1d(s), np.arange(_TAYLOR_TERMS + 1))
    return powers


def _horner(high_first: list[float], s: float) -> float:
    value = 0.0
    for c in high_first:
        value = value * s + c
    return value


def _root(coefficients: np.ndarray, lo: float, hi: float, span: float) -> float:
    """The zero of the polynomial sum c_k s^k in [lo, hi], where it falls from >= 0 to < 0:
    Newton's method kept inside the bracket, bisection where it would leave it."""
    poly = coefficients[::-1].tolist()
    derivative = (coefficients[1:] * np.arange(1, coefficients.size))[::-1].tolist()
    g_lo, g_hi = max(_horner(poly, lo), 0.0), _horner(poly, hi)
    s = lo + (hi - lo) * g_lo / (g_lo - g_hi)
    for _ in range(200):
        value = _horner(poly, s)
        if value >= 0:
            lo = s
        else:
            hi = s
        slope = _horner(derivative, s)
        newton = s - value / slope if slope != 0 else math.nan
        if hi - lo <= 4e-16 * span or abs(newton - s) <= 1e-16 * span:
            return newton if lo <= newton <= hi else s
        s = newton if lo < newton < hi else 0.5 * (lo + hi)
    return s


def _locate(mode: _Mode, z: np.ndarray, span: float) -> tuple[float | None, np.ndarray]:
    """Run mode from z over span on the exact trajectory: (None, z at the end) when its guards
    hold throughout, else (s, z(s)) at the first zero of a guard."""
    pieces = max(1, math.ceil(mode.norm * span))
    piece = span / pieces
    start = 0.0
    for _ in range(pieces):
        terms = _series(mode, z)
        grid = _powers(_SAMPLES * piece)
        values = mode.guards @ terms.T @ grid.T  # guards x samples
        if values.size:
            values[:, 0] = np.maximum(values[:, 0], 0.0)
            below = np.nonzero((values < 0).any(axis=0))[0]
            if below.size:
                j = int(below[0])
                coefficients = mode.guards @ terms.T
                roots = [
                    _root(c, _SAMPLES[j - 1] * piece, _SAMPLES[j] * piece, piece)
                    for c, v in zip(coefficients, values[:, j])
                    if v < 0
                ]
                s = min(roots)
                return start + s, _powers(s)[0] @ terms
        z = _powers(piece)[0] @ terms
        start += piece
    return None, z


def _switch(modes: Modes, mode: _Mode, z: np.ndarray, h: float) -> tuple[_Mode, np.ndarray, int]:
    """One step of h from z in mode, switching at each zero of a guard: (mode, z, events) at its end."""
    s, events = 0.0, 0
    while True:
        where, z = _locate(mode, z, h - s)
        if where is None:
            return mode, z, events
        events += 1
        if events > _EVENTS_PER_STEP:
            raise InfeasibleDesign(
                f"the torque limit and the anti-windup switch more than {_EVENTS_PER_STEP} times "
                f"within one step of {h:g}: the loop chatters on the limit; give a shorter step "
                "or another anti-windup"
            )
        s += where
        mode, z = _classify(modes, _onto(mode, z), h, exclude=mode.key)


def _onto(mode: _Mode, z: np.ndarray) -> np.ndarray:
    """z moved back onto the sliding mode's surface (u = +-limit, and u' = 0 with the filter): the
    slide keeps it there in exact arithmetic, and rounding would otherwise drift it off over a
    long slide, where leaving the slide reads the side of the limit."""
    if mode.surface is None or mode.onto is None:  # onto is set with the surface
        return z
    moved, inverse = mode.onto
    z = z.copy()
    z[moved] -= inverse @ (mode.surface @ z)
    return z


def _allocate(samples: int) -> tuple[np.ndarray, np.ndarray]:
    try:
        return np.zeros((samples, 4)), np.zeros(samples, bool)
    except MemoryError:
        raise InfeasibleDesign(
            f"not enough memory for a trace of {samples} samples (about "
            f"{samples * 33 / 2**20:.0f} MiB; the limit is {_MAX_STEPS} steps): give a shorter "
            "duration or a longer step"
        ) from None


def simulate(
    plant: DrivePlant, ctrl: SpeedController, scenario: Scenario, duration: float, step: float | None = None
) -> Trace:
    """The closed loop from rest over [0, duration] on the grid t = k h (module docstring)."""
    h = default_step(plant) if step is None else float(step)
    steps = int(math.ceil(duration / h - 1e-9))
    if steps > _MAX_STEPS:
        raise InfeasibleDesign(f"{steps} steps of {h:g} s exceed the limit of {_MAX_STEPS}; use a longer step")
    N = delay_steps(plant.delay_s, h) if plant.delay_s > 0 else 0
    lay = _layout(plant, ctrl, N == 0)
    modes = _modes(plant, ctrl, lay, scenario)
    hermite = scenario.torque_max is not None
    out, sat = _allocate(steps + 1)  # columns w_m, w_l, shaft torque, motor torque
    load_index = int(round(scenario.load_at_s / h))
    carried = _carried(lay.n, N if N <= _WINDOW_MAX else 0, h, hermite)
    c = np.zeros(carried.size if N <= _WINDOW_MAX else lay.n + _INPUTS)
    c[lay.n + _R], c[lay.n + _ONE] = scenario.reference, 1.0
    with np.errstate(over="ignore", invalid="ignore"):
        if N <= _WINDOW_MAX:
            events = _run(modes, carried, c, out, sat, (h, N, load_index, scenario.load_torque))
        else:
            events = _run_long_delay(modes, lay.n, c, out, sat, (h, N, load_index, scenario.load_torque, hermite))
    return _trace(plant, scenario, out, sat, h, load_index, events)


def _run(
    modes: Modes,
    carried: _Carried,
    c: np.ndarray,
    out: np.ndarray,
    sat: np.ndarray,
    grid: tuple[float, int, int, float],
) -> int:
    """The steps from c at rest, a block of them at a time: out and sat filled in; returns the
    number of switchings located inside steps."""
    h, N, load_index, load_torque = grid
    steps, n = out.shape[0] - 1, carried.n
    if load_index == 0:
        c[n + _TL] = load_torque
    mode, z = _classify(modes, carried.start @ c, h)
    c[:n] = z[:n]
    out[0, 2:] = mode.outputs @ z
    sat[0] = mode.key[0] != 0
    start_slope = float(mode.Z[0] @ z)  # w_m'(0+); before t = 0 the drive is at rest
    stops = sorted({k for k in (N, load_index) if 0 < k < steps} | {steps})
    i, events = 0, 0
    while i < steps:
        if i == load_index and i > 0:  # the load steps in here: the mode is chosen again
            c[n + _TL] = load_torque
            mode, z = _classify(modes, carried.start @ c, h)
            c[:n] = z[:n]
        if N and i == N:  # the delayed speed's first step after t = 0 starts with w_m'(0+)
            c[carried.slopes + 1] = start_slope
        stop = next(k for k in stops if k > i)
        i, mode, found = _block(modes, mode, carried, c, i, min(_BLOCK, stop - i), out, sat, h)
        events += found
    return events


def _block(
    modes: Modes,
    mode: _Mode,
    carried: _Carried,
    c: np.ndarray,
    i: int,
    m: int,
    out: np.ndarray,
    sat: np.ndarray,
    h: float,
) -> tuple[int, _Mode, int]:
    """Up to m steps from sample i in mode by one product, c moved on in place; the first step
    where a guard may turn negative is run by _switch. Returns (the next sample, the mode, the
    switchings located)."""
    if mode.powers is None:
        mode.powers = _powers_of(mode, carried, h)
    if mode.surface is not None:
        c[: carried.n] = _onto(mode, carried.start @ c)[: carried.n]
    size = carried.size
    states = (mode.powers[: m * size] @ c).reshape(m, size)
    ends = states @ carried.end.T
    values = ends @ mode.ends.T  # the outputs, the guards and their rates at each step's end
    take, jump = (m, False) if not mode.guards.shape[0] else _first_switch(mode, carried, c, states, ends, values, h)
    out[i + 1 : i + 1 + take, :2] = states[:take, :2]
    out[i + 1 : i + 1 + take, 2:] = values[:take, :2]
    sat[i + 1 : i + 1 + take] = mode.key[0] != 0
    if take:
        c[:] = states[take - 1]
    i += take
    if take == m:
        return i, mode, 0
    n = carried.n
    if jump:  # a guard reading y'' jumped below zero at the sample: choose the mode there
        mode, z = _classify(modes, carried.start @ c, h)
        c[:n] = z[:n]
        return i, mode, 0
    mode, z, found = _switch(modes, mode, carried.start @ c, h)
    c[:n] = z[:n]
    if carried.window:
        for base, newest in ((n + _CONSTANTS, z[0]), (carried.slopes, mode.Z[0] @ z)):
            c[base : base + carried.window - 1] = c[base + 1 : base + carried.window].copy()
            c[base + carried.window - 1] = newest
    out[i + 1, :2] = z[:2]
    out[i + 1, 2:] = mode.outputs @ z
    sat[i + 1] = mode.key[0] != 0
    return i + 1, mode, found


def _first_switch(
    mode: _Mode, carried: _Carried, c: np.ndarray, states: np.ndarray, ends: np.ndarray, values: np.ndarray, h: float
) -> tuple[int, bool]:
    """The first step of the block where a guard may cross zero: negative at its end, or falling
    at the start and rising at the end with a dip (h/4 times the rates) that could reach zero;
    (index, True) where instead a guard is below zero at a step's start (a jump at the sample)."""
    k = mode.guards.shape[0]
    starts = np.vstack((carried.start @ c, states[:-1] @ carried.start.T))
    before = starts @ mode.ends[2:].T
    g0, rise0 = before[:, :k], before[:, k:]
    g1, rise1 = values[:, 2 : 2 + k], values[:, 2 + k :]
    dips = (g1 < 0) | ((rise0 < 0) & (rise1 > 0) & (np.minimum(g0, g1) < 0.25 * h * (rise1 - rise0)))
    bad = dips.any(axis=1)
    jumped = np.zeros_like(bad)
    if mode.jumps and carried.window:
        size = np.abs(starts) @ np.abs(mode.guards).T + _FULL_PRECISION
        jumped[1:] = (g0[1:] < -_TIE * size[1:]).any(axis=1)
    where = np.flatnonzero(bad | jumped)
    if not where.size:
        return states.shape[0], False
    j = int(where[0])
    return j, bool(jumped[j])


def _run_long_delay(
    modes: Modes, n: int, z: np.ndarray, out: np.ndarray, sat: np.ndarray, grid: tuple[float, int, int, float, bool]
) -> int:
    """_run for a delay of more than _WINDOW_MAX steps, one step at a time: the samples of w_m and
    w_m' that the delay needs are kept in arrays, and z = (x, r, T_L, 1, the hold of y) is set
    from them at each step (carrying them in the state would make S as large as the delay)."""
    h, N, load_index, load_torque, hermite = grid
    steps = out.shape[0] - 1
    hold = _hold(h, hermite, at_end=False)
    speed, slope = np.zeros(steps + 1), np.zeros(steps + 1)  # at the samples; slope[0] from the left
    if load_index == 0:
        z[n + _TL] = load_torque
    mode, z = _classify(modes, z, h)
    out[0, 2:], sat[0] = mode.outputs @ z, mode.key[0] != 0
    start_slope, events = float(mode.Z[0] @ z), 0
    for i in range(steps):
        k = i - N  # the step of w_m that is measured now
        if k >= 0:
            z[n + _Y :] = hold @ (speed[k], start_slope if k == 0 else slope[k], speed[k + 1], slope[k + 1])
        if i == load_index and i > 0:
            z[n + _TL] = load_torque
        if (i == load_index and i > 0) or (mode.jumps and _jumped(mode, z)):
            mode, z = _classify(modes, z, h)
        elif mode.surface is not None:
            z = _onto(mode, z)
        if mode.step is None:
            mode.step = expm(mode.Z * h)
        end = mode.step @ z
        if mode.guards.shape[0] and _dips(mode, z, end, h):
            mode, end, found = _switch(modes, mode, z, h)
            events += found
        speed[i + 1], slope[i + 1] = end[0], mode.Z[0] @ end
        out[i + 1, :2], out[i + 1, 2:], sat[i + 1] = end[:2], mode.outputs @ end, mode.key[0] != 0
        z[:n] = end[:n]
    return events


def _jumped(mode: _Mode, z: np.ndarray) -> bool:
    """A guard below zero (beyond its tie) at a step's start, where y'' and y''' jump."""
    size = np.abs(mode.guards) @ np.abs(z) + _FULL_PRECISION
    return bool(np.any(mode.guards @ z < -_TIE * size))


def _dips(mode: _Mode, z: np.ndarray, end: np.ndarray, h: float) -> bool:
    """_first_switch's test for one step from z to end."""
    k = mode.guards.shape[0]
    g0, rise0 = np.split(mode.ends[2:] @ z, [k])
    g1, rise1 = np.split(mode.ends[2:] @ end, [k])
    return bool(np.any((g1 < 0) | ((rise0 < 0) & (rise1 > 0) & (np.minimum(g0, g1) < 0.25 * h * (rise1 - rise0)))))


def _trace(
    plant: DrivePlant, scenario: Scenario, out: np.ndarray, sat: np.ndarray, h: float, load_index: int, events: int
) -> Trace:
    """The samples as a Trace, once they are checked to lie in floating point."""
    if not np.isfinite(out).all():
        # A reference or load torque near 1e308 takes the states past double precision.
        raise InfeasibleDesign(
            "the simulation leaves floating point: its speeds or torques overflow; "
            "give a smaller reference or load torque"
        )
    peaks = np.max(np.abs(out), axis=0)
    if np.any((peaks > 0) & (peaks < _FULL_PRECISION)):
        # Subnormal samples have fewer than 53 bits: a reference of 1e-320 had given a 6 % overshoot.
        cause = "torque limit" if sat.any() else "reference or load torque"
        raise InfeasibleDesign(
            "the simulation leaves floating point: its speeds or torques are below "
            f"{_FULL_PRECISION:.0e}, where doubles lose their precision; give a larger {cause}"
        )
    samples = out.shape[0]
    load = np.zeros(samples)
    load[load_index:] = scenario.load_torque
    return Trace(
        t=np.arange(samples) * h,
        reference=np.broadcast_to(float(scenario.reference), (samples,)),
        motor_speed=out[:, 0],
        load_speed=out[:, 1],
        motor_torque=out[:, 3],
        shaft_torque=out[:, 2],
        load_torque=load,
        saturated=sat,
        step_s=h,
        load_at_s=load_index * h,
        events=events,
    )
