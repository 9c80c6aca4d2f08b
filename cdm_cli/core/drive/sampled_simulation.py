"""The sampled controller on the continuous drive as built (`cdm simulate --sample-time`).

The controller is core.drive.sampled_controller's program, run as the Python that `cdm export`
writes (core.drive.codegen.python_controller): the torque commands here are the test vectors of
the exported code. The drive is core.drive's mechanics with the torque lag, in the states
x = [w_m, w_l, theta, (lag output)], driven by the command u and the load torque T_L, both
held over each sample (the command by the zero-order hold of the converter, the load step
placed on the sample nearest load_at_s). Over one sample the response is exact:
    x[k+1] = Phi x[k] + Gamma [u[k], T_L[k]],  Phi = e^(A T), by one matrix exponential.
The measurement delay T_m = (d + phi) T, 0 <= phi < 1, is exact too (the modified
z-transform, in state space): the sample y[k] = w_m(kT - T_m) is
    phi = 0:  y[k] = w_m[k - d],
    phi > 0:  y[k] = c (Phi_f x[k-d-1] + Gamma_f [u, T_L][k-d-1]),  Phi_f = e^(A (1 - phi) T),
with y = 0 before the drive starts moving (at rest for t < 0). The computation delay of N
samples applies the command computed from y[k] over [(k + N) T, (k + N + 1) T).

The trace holds the samples t = k T: the speeds, the motor torque (the lag output at kT, or
the held command without a lag), the shaft torque, and the controller's own samples (the
measured speed it read and the command it returned). Between samples it is not sampled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.linalg import expm
from .as_built import DrivePlant
from .sampled_controller import SampledController
from .simulate import Trace

_FULL_PRECISION = np.finfo(float).tiny / np.finfo(float).eps
MAX_LOOP_DELAY = 1000  # samples of delay in the closed-loop matrix, whose eigenvalues decide stability
_FRACTION_SNAP = 1e-9  # a delay within this many samples of a whole number is that number


@dataclass(frozen=True)
class SampledTrace(Trace):
    """Trace at the sample instants, plus the controller's samples."""

    measured_speed: np.ndarray  # y[k], the delayed motor speed the controller read, rad/s
    torque_command: np.ndarray  # the controller's output at sample k, N m
    computation_delay: int  # samples between y[k] and the command's application


def drive_state_space(plant: DrivePlant) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the drive as built: states [w_m, w_l, theta, (lag)], inputs [u, T_L] (core.drive)."""
    lag = plant.torque_lag_s > 0
    n = 4 if lag else 3
    a, b = np.zeros((n, n)), np.zeros((n, 2))
    jm, jl, ks, cs, bl = plant.Jm, plant.Jl, plant.Ks, plant.cs, plant.bl
    a[0, :3] = [-cs / jm, cs / jm, -ks / jm]
    a[1, :3] = [cs / jl, -(cs + bl) / jl, ks / jl]
    a[2, :2] = [1.0, -1.0]
    b[1, 1] = -1.0 / jl
    if lag:
        a[0, 3] = 1.0 / jm
        a[3, 3] = -1.0 / plant.torque_lag_s
        b[3, 0] = 1.0 / plant.torque_lag_s
    else:
        b[0, 0] = 1.0 / jm
    return a, b


def held_input_step(a: np.ndarray, b: np.ndarray, span: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^(A span), int_0^span e^(A s) ds B): one exponential of [[A, B], [0, 0]] span (Van Loan)."""
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a * span, b * span
    exponential = expm(block)
    return exponential[:n, :n], exponential[:n, n:]


@dataclass(frozen=True)
class DelaySplit:
    """T_m = (whole + fraction) T; `lag` is the index shift D of y[k] = p[k - D] (module docstring)."""

    whole: int
    fraction: float

    @property
    def lag(self) -> int:
        return self.whole + (1 if self.fraction > 0 else 0)


def split_delay(delay_s: float, sample_time_s: float) -> DelaySplit:
    ratio = delay_s / sample_time_s
    whole = math.floor(ratio)
    fraction = ratio - whole
    if fraction < _FRACTION_SNAP:
        fraction = 0.0
    elif fraction > 1.0 - _FRACTION_SNAP:
        whole, fraction = whole + 1, 0.0
    return DelaySplit(int(whole), float(fraction))


@dataclass(frozen=True)
class SampledPlant:
    """The drive over one sample: x+ = phi x + gamma v, p = c_p x + d_p v, v = [u, T_L]; y[k] = p[k - lag]."""

    phi: np.ndarray
    gamma: np.ndarray
    c_p: np.ndarray
    d_p: np.ndarray
    lag: int


def sampled_plant(plant: DrivePlant, sample_time_s: float) -> SampledPlant:
    a, b = drive_state_space(plant)
    phi, gamma = held_input_step(a, b, sample_time_s)
    delay = split_delay(plant.delay_s, sample_time_s)
    c = np.zeros(a.shape[0])
    c[0] = 1.0
    if delay.fraction > 0:
        phi_f, gamma_f = held_input_step(a, b, (1.0 - delay.fraction) * sample_time_s)
        return SampledPlant(phi, gamma, c @ phi_f, c @ gamma_f, delay.lag)
    return SampledPlant(phi, gamma, c, np.zeros(2), delay.lag)


def simulate_sampled(
    plant: DrivePlant,
    controller: SampledController,
    *,
    reference: float,
    load_torque: float,
    load_at_s: float,
    duration_s: float,
    computation_delay: int,
) -> SampledTrace:
    """The closed loop from rest over [0, duration] at the samples (module docstring)."""
    from .codegen import python_controller

    T = controller.sample_time_s
    steps = int(math.ceil(duration_s / T - 1e-9))
    model = sampled_plant(plant, T)
    n = model.phi.shape[0]
    # x+ and p in one product with (x, u, T_L)
    stacked = np.vstack((np.hstack((model.phi, model.gamma)), np.concatenate((model.c_p, model.d_p))))
    ctrl = python_controller(controller)
    load_index = int(round(load_at_s / T))
    states = np.zeros((steps + 1, n))
    measured, command, applied = np.zeros(steps + 1), np.zeros(steps + 1), np.zeros(steps + 1)
    pick = np.zeros(steps + 1)  # p[k]
    buffer = np.zeros(n + 2)
    lag, nc = model.lag, computation_delay
    r = float(reference)
    step = ctrl.step
    with np.errstate(over="ignore", invalid="ignore"):  # numbers out of floating point: _trace refuses them
        for k in range(steps + 1):
            if lag == 0:
                y = float(states[k, 0])
            else:
                y = float(pick[k - lag]) if k >= lag else 0.0
            measured[k] = y
            command[k] = step(r, y)
            applied[k] = command[k - nc] if k >= nc else 0.0
            buffer[:n] = states[k]
            buffer[n] = applied[k]
            buffer[n + 1] = load_torque if k >= load_index else 0.0
            result = stacked @ buffer
            pick[k] = result[n]
            if k < steps:
                states[k + 1] = result[:n]
    return _trace(plant, controller, states, measured, command, applied, r, load_torque, load_index, nc)


def _trace(
    plant: DrivePlant,
    controller: SampledController,
    states: np.ndarray,
    measured: np.ndarray,
    command: np.ndarray,
    applied: np.ndarray,
    r: float,
    load_torque: float,
    load_index: int,
    nc: int,
) -> SampledTrace:
    T = controller.sample_time_s
    count = states.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):
        shaft = plant.Ks * states[:, 2] + plant.cs * (states[:, 0] - states[:, 1])
    motor = states[:, 3] if plant.torque_lag_s > 0 else applied
    if not (np.isfinite(states).all() and np.isfinite(command).all() and np.isfinite(shaft).all()):
        raise InfeasibleDesign(
            "the simulation leaves floating point: its speeds or torques overflow; "
            "give a smaller reference or load torque"
        )
    peaks = np.max(np.abs(np.column_stack((states, command))), axis=0)
    if np.any((peaks > 0) & (peaks < _FULL_PRECISION)):
        raise InfeasibleDesign(
            "the simulation leaves floating point: its speeds or torques are below "
            f"{_FULL_PRECISION:.0e}, where doubles lose their precision; give a larger "
            "reference, load torque or torque limit"
        )
    saturated = (np.abs(command) >= controller.torque_max) if controller.limited else np.zeros(count, bool)
    load = np.where(np.arange(count) >= load_index, load_torque, 0.0)
    return SampledTrace(
        t=np.arange(count) * T,
        reference=np.full(count, r),
        motor_speed=states[:, 0].copy(),
        load_speed=states[:, 1].copy(),
        motor_torque=np.array(motor),
        shaft_torque=shaft,
        load_torque=load,
        saturated=saturated,
        step_s=T,
        load_at_s=load_index * T,
        events=0,
        measured_speed=measured,
        torque_command=command,
        computation_delay=nc,
    )


@dataclass(frozen=True)
class LinearLoop:
    """The closed loop without the limit over z = [drive, controller state, the last `lag` values of p,
    the last N commands]: z[k+1] = matrix z[k] + reference r + load T_L[k], the measured speed
    y[k] = measured @ z[k] and the command u[k] = command @ z[k] + command_reference r."""

    matrix: np.ndarray
    reference: np.ndarray
    load: np.ndarray
    measured: np.ndarray
    command: np.ndarray
    command_reference: float
    drive_states: int
    computation_delay: int


def linear_loop(plant: DrivePlant, controller: SampledController, computation_delay: int) -> LinearLoop:
    """The loop of simulate_sampled without the limit, each column one step of the exported controller
    (linear without its limit) and the drive from a unit state or input."""
    from .codegen import python_controller

    linear = SampledController(controller.sample_time_s, controller.Ki, controller.Kp, controller.Kd, controller.Td)
    ctrl = python_controller(linear)
    fields = [f.name for f in linear.state_fields()]
    model = sampled_plant(plant, controller.sample_time_s)
    n, m, lag, nc = model.phi.shape[0], len(fields), model.lag, computation_delay
    size = n + m + lag + nc
    if lag + nc > MAX_LOOP_DELAY:
        raise InfeasibleDesign(
            f"the measurement and computation delays span {lag + nc} samples of {controller.sample_time_s:g} s; the "
            f"stability of the sampled loop is decided for up to {MAX_LOOP_DELAY} (its eigenvalues, one per "
            "sample of delay); give a longer sample time"
        )
    # columns: the unit states, then r = 1 and T_L = 1 from rest
    probes = np.eye(size, size + 2)
    inputs = np.zeros((2, size + 2))
    inputs[0, size], inputs[1, size + 1] = 1.0, 1.0
    steps, measured, command = np.zeros((size, size + 2)), np.zeros(size + 2), np.zeros(size + 2)
    for column in range(size + 2):
        z, r, load = probes[:, column], inputs[0, column], inputs[1, column]
        x, c, p, u = z[:n], z[n : n + m], z[n + m : n + m + lag], z[n + m + lag :]
        for name, value in zip(fields, c):
            setattr(ctrl, name, float(value))
        y = float(x[0]) if lag == 0 else float(p[-1])  # p[k - lag]
        u_new = ctrl.step(r, y)
        u_applied = u_new if nc == 0 else float(u[-1])
        v = np.array([u_applied, load])
        p_new = model.c_p @ x + model.d_p @ v
        steps[:n, column] = model.phi @ x + model.gamma @ v
        steps[n : n + m, column] = [getattr(ctrl, name) for name in fields]
        if lag:
            steps[n + m : n + m + lag, column] = np.concatenate(([p_new], p[:-1]))
        if nc:
            steps[n + m + lag :, column] = np.concatenate(([u_new], u[:-1]))
        measured[column], command[column] = y, u_new
    return LinearLoop(
        steps[:, :size],
        steps[:, size],
        steps[:, size + 1],
        measured[:size],
        command[:size],
        float(command[size]),
        n,
        nc,
    )


def linear_loop_matrix(plant: DrivePlant, controller: SampledController, computation_delay: int) -> np.ndarray:
    """x+ = M x of linear_loop, the loop without the limit from its state alone."""
    return linear_loop(plant, controller, computation_delay).matrix


_BLOCK = 64  # samples of one block of linear_runs
_NORMAL = np.finfo(float).tiny  # the smallest normal double; _trace refuses figures below tiny/eps


def _forced_samples(matrix: np.ndarray, forcing: np.ndarray, outputs: np.ndarray, count: int) -> np.ndarray:
    """outputs @ z[k], k < count, of z[k+1] = M z[k] + f from z[0] = 0, each column of `forcing` one run:
    (count, outputs, runs). With B = _BLOCK, z[jB + i] = M^i z[jB] + z[i] for i = 1 .. B: the powers
    M^1 .. M^B and z[1] .. z[B] by the recursion itself, then one matrix product per block, so that
    the round-off grows as in the recursion."""
    size, runs = forcing.shape
    block = min(_BLOCK, max(count - 1, 1))
    powers, start = np.empty((block, size, size)), np.empty((block, size, runs))  # M^i, z[i], i = 1 .. B
    with np.errstate(over="ignore", invalid="ignore"):  # numbers out of floating point: _trace refuses them
        powers[0], start[0] = matrix, forcing
        for i in range(1, block):
            powers[i] = matrix @ powers[i - 1]
            start[i] = matrix @ start[i - 1] + forcing
        powers[np.abs(powers) < _NORMAL] = 0.0  # subnormal powers of fast poles: slow, and below round-off
        stacked, offsets = powers.reshape(block * size, size), start.reshape(block * size, runs)
        parts, current, total = [outputs @ np.zeros((size, runs)), outputs @ start], start[-1], 1 + block
        while total < count:
            samples = (stacked @ current + offsets).reshape(block, size, runs)
            parts.append(outputs @ samples)
            current, total = samples[-1], total + block
    wanted: np.ndarray = np.concatenate([part.reshape(-1, outputs.shape[0], runs) for part in parts])[:count]
    return wanted


def linear_runs(
    plant: DrivePlant,
    controller: SampledController,
    loop: LinearLoop,
    inputs: tuple[tuple[float, float], ...],
    count: int,
) -> list[SampledTrace]:
    """simulate_sampled without the limit from rest, the load torque from t = 0, by the loop's
    matrix: one trace of `count` samples for each (reference, load torque) of `inputs`. A controller
    with a torque limit is refused: the matrix is the loop without it."""
    if controller.limited:
        raise ValueError("linear_runs: the loop's matrix has no torque limit; simulate_sampled runs a limited one")
    n, nc = loop.drive_states, loop.computation_delay
    size = loop.matrix.shape[0]
    forcing = np.column_stack([r * loop.reference + load * loop.load for r, load in inputs])
    outputs = np.vstack((np.eye(n, size), loop.measured, loop.command))
    samples = _forced_samples(loop.matrix, forcing, outputs, count)
    traces = []
    for run, (r, load) in enumerate(inputs):
        states, measured = samples[:, :n, run], samples[:, n, run]
        command = samples[:, n + 1, run] + loop.command_reference * r
        applied = np.concatenate((np.zeros(min(nc, count)), command[: max(count - nc, 0)]))
        traces.append(_trace(plant, controller, states, measured, command, applied, r, load, 0, nc))
    return traces


def sampled_loop_stable(plant: DrivePlant, controller: SampledController, computation_delay: int) -> tuple[bool, float]:
    """(stable, largest |eigenvalue|) of linear_loop_matrix."""
    largest = float(np.max(np.abs(np.linalg.eigvals(linear_loop_matrix(plant, controller, computation_delay)))))
    return largest < 1.0, largest
