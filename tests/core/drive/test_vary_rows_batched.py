"""The batched steps of vary's as-built rows against the same computation one matrix, one row or one
step at a time.

References, each computed separately:
- core.numerics.linalg.expm of each matrix alone, and scipy.linalg.expm, for a stack of matrices;
- core.drive.simulate._discretize of each row alone, for a stack of rows;
- the recursion x_(j+1) = Phi x_j + C u + g0 y_j + g1 y_(j+1), y_j = w_m(j - N), stepped one step at a
  time in the test, for the samples that core.drive.as_built_rows._run takes 128 steps per product.
"""

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import expm as scipy_expm

from cdm_cli.core.drive import as_built_rows as rows_module
from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.as_built_loop import SpeedController
from cdm_cli.core.drive.simulate import _discretize, _model
from cdm_cli.core.numerics.linalg import expm


def test_expm_of_a_stack_is_each_matrix_alone_bit_for_bit():
    """40 matrices of entries up to 1e-3 to 4 (0 to 7 squarings, one zero matrix) in one call: each result
    equals expm of that matrix alone exactly (its own squarings), and scipy's to 1e-12 of its norm."""
    rng = np.random.default_rng(5)
    for n in (1, 4, 11):
        stack = rng.normal(size=(40, n, n)) * rng.choice([1e-3, 0.3, 1.0, 4.0], size=(40, 1, 1))
        stack[7] = 0.0
        together = expm(stack)
        for k in range(stack.shape[0]):
            alone = expm(stack[k])
            assert np.array_equal(together[k], alone)
            want = scipy_expm(stack[k])
            assert np.max(np.abs(alone - want)) <= 1e-12 * max(1.0, np.max(np.abs(want)))


def _rows(count, delay_s):
    rng = np.random.default_rng(9)
    plants = [
        DrivePlant(
            Jm=rng.uniform(0.3, 0.7),
            Jl=rng.uniform(0.3, 0.7),
            Ks=rng.uniform(0.3, 0.7),
            cs=rng.uniform(0.0, 0.05),
            bl=0.0,
            torque_lag_s=rng.uniform(0.05, 0.3),
            delay_s=delay_s,
        )
        for _ in range(count)
    ]
    controller = SpeedController(ki=0.4, kp=1.2, kd=0.8, Td=0.2, kr=0.4)
    return plants, controller


@pytest.mark.parametrize("feedback", [False, True])
def test_discretize_of_a_stack_is_each_row_alone_bit_for_bit(feedback):
    """Eight drives with their own step h, discretized in one call: each [Phi, Gz, G0 - G1, G1] equals
    _discretize of that row alone exactly."""
    plants, controller = _rows(8, 0.0 if feedback else 0.4)
    steps = np.geomspace(1e-3, 1e-1, len(plants))
    models = [_model(p, controller, 0, False) for p in plants]
    together = _discretize(*(np.array([m[i] for m in models]) for i in range(3)), steps, feedback)
    for k, (model, h) in enumerate(zip(models, steps)):
        assert np.array_equal(together[k], _discretize(model[0], model[1], model[2], float(h), feedback))


@pytest.mark.parametrize("delay", [0, 1, 2, 5])
def test_run_is_the_recursion_stepped_one_step_at_a_time(delay):
    """Five drives with a delay of `delay` steps (0: the feedback inside Phi) over 300 steps (three
    products of 128 and a part): _run's samples of w_m and w_l after a unit reference step and a load
    step, and the motor torque v = c_v x + d_v y after the load step, equal the recursion stepped one
    step at a time in the test to 1e-12 of each trace's largest value."""
    h = 0.05
    plants, controller = _rows(5, delay * h)
    plants = [dataclasses.replace(p, delay_s=delay * h) for p in plants]
    matrices = rows_module._step_matrices(plants, [controller] * len(plants), [h] * len(plants))
    phi, inputs, g0, g1, cv, dv = matrices
    load_torques = np.linspace(0.2, 1.0, len(plants))
    steps = 300
    samples = rows_module._run(matrices, delay, load_torques, steps)
    for r in range(len(plants)):
        for which, (u, traces) in enumerate(
            [((0.0, load_torques[r]), (*samples.load_step, samples.torque))]
            + ([((1.0, 0.0), samples.reference)] if delay else [])
        ):
            x = np.zeros(phi.shape[1])
            motor, load, torque = [0.0], [0.0], [0.0]
            history = [0.0] * (steps + 1)  # w_m(j), 0 before t = 0
            for j in range(steps):
                y_now = history[j - delay] if j >= delay else 0.0
                y_next = history[j + 1 - delay] if j + 1 >= delay else 0.0
                x = phi[r] @ x + inputs[r] @ np.array(u)
                if delay:
                    x = x + g0[r] * y_now + g1[r] * y_next
                history[j + 1] = x[0]
                motor.append(x[0])
                load.append(x[1])
                torque.append(cv[r] @ x + dv[r] * (history[j + 1 - delay] if j + 1 >= delay else 0.0))
            wanted = (motor, load, torque) if which == 0 else (motor, load)
            for got, want in zip(traces, wanted):
                want = np.array(want)
                scale = np.max(np.abs(want))
                assert scale > 0
                assert np.max(np.abs(got[r, : steps + 1] - want)) <= 1e-12 * scale


def test_lead_trimmed_is_numerics_trim():
    """Rows with leading zeros (-0.0 among them), a NaN, and the zero polynomial: as numerics.delayed.trim."""
    from cdm_cli.core.drive.as_built_loop import _lead_trimmed
    from cdm_cli.core.numerics.delayed import trim

    for row in ([0.0, -0.0, 2.0, 0.0], [3.0, 0.0], [-0.0, 1e-300], [0.0, np.nan, 1.0], [0.0, 0.0], [5.0]):
        p = np.array(row)
        assert np.array_equal(_lead_trimmed(p), trim(p), equal_nan=True)


def test_closed_loop_is_its_formulas_with_numpys_polynomial_functions():
    """closed_loop of damped drives with and without lag, m-IPD and PI controllers: its polynomials equal
    (bit for bit) the formulas of its docstring written with np.polyadd, np.polysub, np.polymul and
    numerics.delayed.trim."""
    from cdm_cli.core.drive.as_built_loop import closed_loop, loop_polynomials
    from cdm_cli.core.numerics.delayed import trim

    plants, mipd = _rows(4, 0.0)
    plants += [dataclasses.replace(p, torque_lag_s=0.0, cs=0.0) for p in plants[:2]]
    for controller in (mipd, SpeedController(ki=0.3, kp=0.9, kr=0.5)):
        for plant in plants:
            loop = closed_loop(plant, controller)
            num, den = loop_polynomials(plant, controller)
            a_lag = np.polymul(controller.denominator(), plant.torque_lag())
            torque, load = plant.torque_numerators(), plant.load_torque_numerators()
            wanted = {
                "characteristic": trim(np.polyadd(den, num)),
                "reference load": trim(np.polymul(controller.reference_numerator(), torque["load"])),
                "reference drive": trim(np.polymul(controller.reference_numerator(), torque["drive"])),
                "load_torque drive": trim(np.polymul(load["drive"], a_lag)),
                "load_torque load": trim(
                    np.polysub(np.polymul(load["load"], a_lag), np.polymul([1.0, 0.0], controller.feedback_numerator()))
                ),
            }
            got = {
                "characteristic": loop.characteristic,
                **{f"reference {k}": v for k, v in loop.reference.items()},
                **{f"load_torque {k}": v for k, v in loop.load_torque.items()},
            }
            for key, want in wanted.items():
                assert np.array_equal(got[key], want), key


def test_gain_crossings_rows_are_loop_margins_rows_crossings():
    """k/(s (s + 1)) for k = 0.5, 2, 10: |L(jw)| = 1 at w^2 = (sqrt(1 + 4 k^2) - 1)/2 (from
    w^2 (w^2 + 1) = k^2), to 1e-12; and equal to loop_margins_rows' crossings."""
    from cdm_cli.core.numerics.margins import gain_crossings_rows, loop_margins_rows

    gains = np.array([0.5, 2.0, 10.0])
    num = np.column_stack((np.zeros(3), np.zeros(3), gains))
    den = np.tile([1.0, 1.0, 0.0], (3, 1))
    found = gain_crossings_rows(num, den)
    assert np.array_equal(found, loop_margins_rows(num, den).gain_crossings, equal_nan=True)
    for row, k in zip(found, gains):
        crossings = row[np.isfinite(row)]
        assert crossings.size == 1
        assert crossings[0] == pytest.approx(math.sqrt((math.sqrt(1 + 4 * k**2) - 1) / 2), rel=1e-12)


def test_closed_loops_rows_are_each_loop_alone():
    """Drives with and without lag, under an m-IPD and a PI controller, in one call: each loop's N_r,
    D_r and closed-loop polynomials are loop_polynomials' and closed_loop's (each pair alone) to
    1e-13 of the polynomial's largest coefficient (products of one to three factors, summed in
    another order), of the same degree."""
    from cdm_cli.core.drive.as_built_loop import closed_loop, closed_loops_rows, loop_polynomials

    plants, mipd = _rows(6, 0.0)
    plants += [dataclasses.replace(p, torque_lag_s=0.0) for p in plants[:3]]
    pi = SpeedController(ki=0.3, kp=0.9, kr=0.5)
    pairs = [(p, c) for p in plants for c in (mipd, pi)]
    loops, closed = closed_loops_rows([p for p, _ in pairs], [c for _, c in pairs])

    def same(got, want):
        assert got.shape == want.shape
        assert np.max(np.abs(got - want)) <= 1e-13 * np.max(np.abs(want))

    for (p, c), loop, together in zip(pairs, loops, closed):
        alone = closed_loop(p, c)
        for got, want in zip(loop, loop_polynomials(p, c)):
            same(got, want)
        same(together.characteristic, alone.characteristic)
        for key in ("load", "drive"):
            same(together.reference[key], alone.reference[key])
            same(together.load_torque[key], alone.load_torque[key])
