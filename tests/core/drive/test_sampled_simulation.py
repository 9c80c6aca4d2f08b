"""`cdm simulate --sample-time`: the sampled controller on the continuous drive as built.

References, each computed independently in this file:
  * a fine-grained simulation: classical RK4 with 32 (or 30) steps per sample on the drive's
    differential equations written out here from core/drive/as_built.py's docstring, the command held
    over each sample, the measurement delay read off the fine grid (the delays are chosen to
    land on it) and the computation delay as a queue of commands;
  * for the linear loop the controller is the Tustin difference equation of
    core.drive.discrete.sample_design (its polynomials substituted, not this program);
  * with the torque limit, the clamping controller is written again below in the integral I
    (the program keeps J = I - Kp r), from the equations of core/drive/sampled_controller.py's docstring;
  * the poles of the sampled loop from python-control (c2d of the drive, a delay of whole
    samples as z^-n, the controller's transfer function, feedback).
RK4's error at these steps is below 1e-10 of the peak; the tolerances are 1e-8 of the peak.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from cdm_cli.api import load_spec, simulate
from cdm_cli.api._shared import design_of
from cdm_cli.core.drive.discrete import sample_design
from cdm_cli.core.drive.sampled_controller import SampledController
from cdm_cli.core.drive.sampled_simulation import sampled_loop_stable, simulate_sampled, split_delay

SPEC = "specs/measured-drive.yaml"


def _drive_and_design(delay_s=None):
    spec = load_spec(SPEC)
    design, _ = design_of(spec)
    drive = spec.to_drive()
    if delay_s is not None:
        drive = dataclasses.replace(drive, delay_s=delay_s)
    return drive, design


def _derivative(drive, x, u, load):
    """Jm wm' = Tm - Ts, Jl wl' = Ts - TL - bl wl, Ts = Ks th + cs (wm - wl), th' = wm - wl,
    T Tm' = u - Tm (core/drive/as_built.py)."""
    wm, wl, th, tm = x
    ts = drive.Ks * th + drive.cs * (wm - wl)
    return np.array(
        [(tm - ts) / drive.Jm, (ts - load - drive.bl * wl) / drive.Jl, wm - wl, (u - tm) / drive.torque_lag_s]
    )


def _fine_run(drive, sample_time, samples, substeps, controller_step, computation_delay, load, load_index):
    """RK4 on the fine grid; returns (motor speed at the samples, commands)."""
    h = sample_time / substeps
    delay_steps = round(drive.delay_s / h)
    assert abs(delay_steps * h - drive.delay_s) < 1e-12 * sample_time
    fine_wm = [0.0]
    x = np.zeros(4)
    commands, speeds = [], []
    for k in range(samples):
        index = k * substeps - delay_steps
        y = fine_wm[index] if index >= 0 else 0.0
        commands.append(controller_step(y))
        u = commands[k - computation_delay] if k >= computation_delay else 0.0
        torque_load = load if k >= load_index else 0.0
        speeds.append(x[0])
        for _ in range(substeps):
            k1 = _derivative(drive, x, u, torque_load)
            k2 = _derivative(drive, x + h / 2 * k1, u, torque_load)
            k3 = _derivative(drive, x + h / 2 * k2, u, torque_load)
            k4 = _derivative(drive, x + h * k3, u, torque_load)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            fine_wm.append(x[0])
    return np.array(speeds), np.array(commands)


def _difference_equation(design, sample_time, reference):
    """u[k] from the Tustin coefficients of core.drive.discrete.sample_design."""
    sampled = sample_design(design, sample_time, "tustin")
    a, br, by = (np.array(v) for v in (sampled.denominator, sampled.reference_numerator, sampled.feedback_numerator))
    ys, us = [], []

    def step(y):
        ys.append(y)
        k = len(ys) - 1
        u = sum(br[i] * reference - by[i] * ys[k - i] for i in range(a.size) if k >= i)
        u -= sum(a[i] * us[k - i] for i in range(1, a.size) if k >= i)
        us.append(u)
        return u

    return step


def _clamping_controller(gains, sample_time, reference, limit):
    """The clamp of core/drive/sampled_controller.py in the integral I itself: I += Ki T/2 (e + e_prev)
    unless u lies beyond the limit with the error driving it further."""
    ki, kp, kd, td = gains.Ki, gains.Kp, gains.Kd, gains.Td
    a_f, b_f, c_d = (
        (2 * td - sample_time) / (2 * td + sample_time),
        sample_time / (2 * td + sample_time),
        2 * kd / (2 * td + sample_time),
    )
    state = {"I": 0.0, "e": 0.0, "y": 0.0, "w": 0.0, "u": 0.0}

    def command(integral, y):
        w = integral - kp * y
        return w, a_f * state["u"] + b_f * (w + state["w"]) - c_d * (y - state["y"])

    def step(y):
        e = reference - y
        integral = state["I"] + ki * sample_time / 2 * (e + state["e"])
        w, u = command(integral, y)
        if (u > limit and e > 0) or (u < -limit and e < 0):
            integral = state["I"]
            w, u = command(integral, y)
        state.update(I=integral, e=e, y=y, w=w, u=u)
        return min(max(u, -limit), limit)

    return step


@pytest.mark.parametrize(
    "delay_s, sample_time, substeps, computation_delay",
    [
        (2e-4, 1e-4, 32, 1),  # two whole samples
        (2.5e-4, 1e-4, 32, 1),  # 2.5 samples: the modified z-transform's fraction
        (2e-4, 1.5e-4, 30, 0),  # 1.333 samples, no computation delay
        (0.0, 1e-4, 32, 2),
    ],
)
def test_the_linear_sampled_loop_matches_a_fine_simulation(delay_s, sample_time, substeps, computation_delay):
    drive, design = _drive_and_design(delay_s)
    samples, reference, load, load_index = 900, 10.0, 0.5, 500
    speeds, commands = _fine_run(
        drive,
        sample_time,
        samples,
        substeps,
        _difference_equation(design, sample_time, reference),
        computation_delay,
        load,
        load_index,
    )
    controller = SampledController.from_gains(design.physical_gains, sample_time)
    trace = simulate_sampled(
        drive,
        controller,
        reference=reference,
        load_torque=load,
        load_at_s=load_index * sample_time,
        duration_s=(samples - 1) * sample_time,
        computation_delay=computation_delay,
    )
    assert trace.t.size == samples
    assert np.max(np.abs(trace.motor_speed - speeds)) <= 1e-8 * np.max(np.abs(speeds))
    assert np.max(np.abs(trace.torque_command - commands)) <= 1e-8 * np.max(np.abs(commands))
    # The drive moves once the first command acts (t > N T); the controller sees that T_m later.
    first = int(np.argmax(trace.measured_speed != 0))
    assert first == math.floor(delay_s / sample_time + 1e-9) + computation_delay + 1


def test_the_saturated_sampled_loop_matches_a_fine_simulation_with_the_clamp_written_in_i():
    drive, design = _drive_and_design(2.5e-4)
    sample_time, samples, reference, limit = 1e-4, 1500, 60.0, 5.0
    speeds, commands = _fine_run(
        drive,
        sample_time,
        samples,
        32,
        _clamping_controller(design.physical_gains, sample_time, reference, limit),
        1,
        0.5,
        1200,
    )
    controller = SampledController.from_gains(design.physical_gains, sample_time, limit, "clamp")
    trace = simulate_sampled(
        drive,
        controller,
        reference=reference,
        load_torque=0.5,
        load_at_s=1200 * sample_time,
        duration_s=(samples - 1) * sample_time,
        computation_delay=1,
    )
    assert np.count_nonzero(trace.saturated) > 100
    assert np.max(np.abs(trace.torque_command - commands)) <= 1e-8 * limit
    assert np.max(np.abs(trace.motor_speed - speeds)) <= 1e-8 * reference


@pytest.mark.parametrize("computation_delay", [0, 1, 3])
def test_the_sampled_loop_poles_agree_with_python_control(computation_delay):
    """Whole-sample delay (2 samples): the loop z^-(2 + N) P(z) C_y(z) in python-control."""
    import control

    drive, design = _drive_and_design()
    sample_time = 1e-4
    n = 4
    a = np.zeros((n, n))
    a[0] = [-drive.cs / drive.Jm, drive.cs / drive.Jm, -drive.Ks / drive.Jm, 1 / drive.Jm]
    a[1] = [drive.cs / drive.Jl, -(drive.cs + drive.bl) / drive.Jl, drive.Ks / drive.Jl, 0]
    a[2] = [1, -1, 0, 0]
    a[3] = [0, 0, 0, -1 / drive.torque_lag_s]
    b = np.array([[0], [0], [0], [1 / drive.torque_lag_s]])
    plant = control.c2d(control.ss(a, b, [[1, 0, 0, 0]], [[0]]), sample_time, "zoh")
    shift = round(drive.delay_s / sample_time) + computation_delay
    delay = control.tf([1], [1] + [0] * shift, sample_time)
    sampled = sample_design(design, sample_time, "tustin")
    cy = control.tf(list(sampled.feedback_numerator), list(sampled.denominator), sample_time)
    loop = control.feedback(control.ss(plant * delay), control.ss(cy))
    expected = float(np.max(np.abs(control.poles(loop))))
    controller = SampledController.from_gains(design.physical_gains, sample_time, 5.0)
    stable, largest = sampled_loop_stable(drive, controller, computation_delay)
    assert largest == pytest.approx(expected, abs=1e-7)
    assert stable == (expected < 1)


def test_a_slow_sample_time_and_long_computation_delay_make_the_loop_unstable_and_it_says_so():
    run = simulate(SPEC, sample_time=2e-3, computation_delay=3, limit=False)
    data = run.to_dict()
    assert data["sampled"]["stable"] is False and data["sampled"]["largest_pole_magnitude"] > 1
    assert run.problems and "sampled" in run.problems[0]


def test_the_json_names_the_anti_windup_and_the_controller_columns():
    for mode in ("clamp", "back-calculation", "none"):
        data = simulate(SPEC, reference=100.0, sample_time=1e-4, anti_windup=mode).to_dict()
        assert data["scenario"]["anti_windup"] == data["sampled"]["anti_windup"] == mode
        assert data["metrics"]["saturated"] is True
        assert len(data["trace"]["torque_command"]) == len(data["trace"]["t"])
    back = simulate(SPEC, reference=100.0, sample_time=1e-4, anti_windup="back-calculation").to_dict()
    gains = design_of(load_spec(SPEC))[0].physical_gains
    assert gains.Kd < 0  # this design's Kd: sqrt(Kd/Ki) has no value, and Tt = Kp/Ki
    assert back["sampled"]["tracking_time_s"] == pytest.approx(gains.Kp / gains.Ki, rel=1e-15)


def test_windup_without_anti_windup_overshoots_more():
    """The integral that runs on while the limit holds the torque must be paid back: more overshoot."""
    metrics = {
        mode: simulate(SPEC, reference=100.0, sample_time=1e-4, anti_windup=mode).to_dict()["metrics"]
        for mode in ("clamp", "none")
    }
    assert metrics["none"]["load"]["overshoot_pct"] > metrics["clamp"]["load"]["overshoot_pct"] + 1.0


def test_split_delay_snaps_near_whole_samples():
    assert split_delay(2e-4, 1e-4).whole == 2 and split_delay(2e-4, 1e-4).fraction == 0.0
    assert split_delay(3e-4, 1e-4).fraction == 0.0  # 2.9999999999999996 samples in floating point
    assert split_delay(2.5e-4, 1e-4).fraction == pytest.approx(0.5) and split_delay(2.5e-4, 1e-4).lag == 3


@pytest.mark.parametrize(
    "arguments, name",
    [
        ({"step": 1e-4}, "step"),
        ({"baseline": "pi"}, "baseline"),
        ({"computation_delay": -1}, "computation_delay"),
        ({"computation_delay": 1.5}, "computation_delay"),
        ({"anti_windup": "freeze"}, "anti_windup"),
        ({"tracking_time": 0.01}, "tracking_time"),
    ],
)
def test_bad_sampled_arguments_are_refused(arguments, name):
    from cdm_cli.errors import ArgumentError

    with pytest.raises(ArgumentError) as caught:
        simulate(SPEC, sample_time=1e-4, **arguments)
    assert name in caught.value.arguments


def test_a_computation_delay_needs_a_sample_time_and_the_spec_sets_it():
    from cdm_cli.errors import ArgumentError

    with pytest.raises(ArgumentError):
        simulate(SPEC, computation_delay=1)
    text = Path(SPEC).read_text() + "sampling:\n  computation_delay: 0\n"
    data = simulate(text, sample_time=1e-4).to_dict()
    assert data["sampled"]["computation_delay_samples"] == 0
    assert simulate(text, sample_time=1e-4, computation_delay=2).to_dict()["sampled"]["computation_delay_samples"] == 2


def test_a_slow_sample_time_gets_a_run_of_its_own_length_and_too_short_a_run_names_the_sample_time():
    run = simulate(SPEC, sample_time=0.05)
    assert run.run.trace.t.size >= 200
    from cdm_cli.errors import ArgumentError

    with pytest.raises(ArgumentError) as caught:
        simulate(SPEC, sample_time=1e-3, duration=0.005)
    assert caught.value.arguments == ("duration", "sample_time")


def test_a_delay_of_more_than_1000_samples_is_refused_with_exit_3():
    from cdm_cli.errors import InfeasibleDesign

    with pytest.raises(InfeasibleDesign, match="1000"):
        simulate(SPEC, sample_time=1e-7, duration=1e-3)
