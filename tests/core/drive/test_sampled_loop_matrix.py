"""The sampled loop's step and load step by its matrix (sampled_simulation.linear_runs, the default of
sampled_loop.sampled_actual) against the exported controller run sample by sample.

Reference: simulate_sampled, which runs the Python that `cdm export` writes one sample at a time on
the drive held over each sample (sampled_actual(..., runs="exported") uses it); it shares no code with
the matrix runs but the drive's sampled model. Without a torque limit the two are the same linear
loop, so they must agree to round-off: 1e-9 relative on every figure, 1e-12 of the peak on every
sample of the traces.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from cdm_cli.api import load_spec
from cdm_cli.api._shared import design_of
from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.sampled_controller import SampledController
from cdm_cli.core.drive.sampled_loop import SampledActual, sampled_actual
from cdm_cli.core.drive.sampled_simulation import linear_loop, linear_runs, simulate_sampled
from cdm_cli.errors import InfeasibleDesign

SPEC = "specs/measured-drive.yaml"  # cs 0.05 N m s/rad, torque lag 0.5 ms, delay 0.2 ms
SAMPLE_TIMES = (1e-4, 1.5e-4, 2.5e-4)


def _nominal() -> tuple[DrivePlant, Any]:
    spec = load_spec(SPEC)
    result, _ = design_of(spec)
    return spec.to_drive(), result.physical_gains


def _random_drive(rng: np.random.Generator, nominal: DrivePlant, index: int) -> tuple[DrivePlant, float, int]:
    """A varied drive, its sample time and computation delay: delays of whole samples on even
    indices, fractions of a sample on odd ones; no lag every third, no damping every fourth."""
    T = SAMPLE_TIMES[index % 3]
    whole = int(rng.integers(0, 4))
    delay = whole * T if index % 2 == 0 else (whole + rng.uniform(0.05, 0.95)) * T
    drive = dataclasses.replace(
        nominal,
        Jl=nominal.Jl * rng.uniform(0.8, 1.2),
        Ks=nominal.Ks * rng.uniform(0.8, 1.2),
        cs=0.0 if index % 4 == 0 else nominal.cs * rng.uniform(0.5, 2.0),
        bl=0.0 if index % 4 == 0 else float(rng.uniform(0.0, 0.02)),
        torque_lag_s=0.0 if index % 3 == 0 else nominal.torque_lag_s * rng.uniform(0.5, 1.5),
        delay_s=delay,
    )
    return drive, T, int(rng.integers(0, 2))


def _figures(actual: Any, prefix: str = "") -> dict[str, Any]:
    """Every field of the result, nested ones flattened to dotted names."""
    out: dict[str, Any] = {}
    items = (
        actual.items()
        if isinstance(actual, dict)
        else ((f.name, getattr(actual, f.name)) for f in dataclasses.fields(actual))
    )
    for name, value in items:
        if dataclasses.is_dataclass(value) or isinstance(value, dict):
            out.update(_figures(value, f"{prefix}{name}."))
        else:
            out[prefix + name] = value
    return out


def _assert_same_figures(fast: SampledActual, slow: SampledActual, where: str) -> None:
    a, b = _figures(fast), _figures(slow)
    assert a.keys() == b.keys()
    for name, wanted in b.items():
        got = a[name]
        if isinstance(wanted, float) and not isinstance(wanted, bool):
            # overshoot_pct is (peak - 1) 100: round-off is relative to the step's 100 %, not to itself
            scale = 100.0 if name.endswith("overshoot_pct") else 0.0
            assert got == pytest.approx(wanted, rel=1e-9, abs=1e-9 * scale), (where, name)
        else:
            assert got == wanted, (where, name)


def test_the_figures_by_the_matrix_are_the_exported_controller_s_on_random_drives() -> None:
    nominal, gains = _nominal()
    rng = np.random.default_rng(20261220)
    compared = 0
    for index in range(26):
        drive, T, computation_delay = _random_drive(rng, nominal, index)
        # a torque limit on the controller is dropped by both: the figures are of the linear loop
        controller = SampledController.from_gains(gains, T, 5.0 if index % 5 == 0 else None)
        fast = sampled_actual(drive, controller, computation_delay, 0.5)
        slow = sampled_actual(drive, controller, computation_delay, 0.5, runs="exported")
        _assert_same_figures(fast, slow, f"drive {index}: {drive}, T {T}, N {computation_delay}")
        compared += fast.stable
    assert compared >= 20


@pytest.mark.parametrize("lag, delay_samples, computation_delay", [(0.0, 1.4, 0), (5e-4, 2.0, 2), (5e-4, 0.0, 0)])
def test_the_traces_by_the_matrix_are_the_exported_controller_s_sample_by_sample(
    lag: float, delay_samples: float, computation_delay: int
) -> None:
    """9001 samples: 140 blocks of 64 after the first 65, the last one in part."""
    nominal, gains = _nominal()
    T = 1e-4
    drive = dataclasses.replace(nominal, torque_lag_s=lag, delay_s=delay_samples * T, bl=0.01)
    controller = SampledController.from_gains(gains, T)
    count = 9001
    loop = linear_loop(drive, controller, computation_delay)
    fast = linear_runs(drive, controller, loop, ((1.0, 0.0), (0.3, 0.5)), count)
    for trace, (reference, load) in zip(fast, ((1.0, 0.0), (0.3, 0.5))):
        slow = simulate_sampled(
            drive,
            controller,
            reference=reference,
            load_torque=load,
            load_at_s=0.0,
            duration_s=(count - 1) * T,
            computation_delay=computation_delay,
        )
        assert trace.t.shape == slow.t.shape == (count,)
        for name in ("motor_speed", "load_speed", "motor_torque", "shaft_torque", "measured_speed", "torque_command"):
            got, wanted = getattr(trace, name), getattr(slow, name)
            assert np.max(np.abs(got - wanted)) <= 1e-12 * np.max(np.abs(wanted)), name
        assert np.array_equal(trace.load_torque, slow.load_torque)


@pytest.mark.filterwarnings("error::RuntimeWarning")  # refused with a message, not warned of on the way
@pytest.mark.parametrize("load_torque", [1e-300, 1.7e308])
def test_a_load_step_out_of_floating_point_is_refused_as_the_exported_run_refuses_it(load_torque: float) -> None:
    nominal, gains = _nominal()
    controller = SampledController.from_gains(gains, 1e-4)
    with pytest.raises(InfeasibleDesign) as slow:
        sampled_actual(nominal, controller, 1, load_torque, runs="exported")
    with pytest.raises(InfeasibleDesign) as fast:
        sampled_actual(nominal, controller, 1, load_torque)
    assert str(fast.value) == str(slow.value)
    assert "leaves floating point" in str(fast.value)


def test_a_limited_controller_is_not_run_by_the_matrix() -> None:
    """The matrix is the loop without the limit: a saturating run would be wrong, so it is refused."""
    nominal, gains = _nominal()
    controller = SampledController.from_gains(gains, 1e-4, 5.0)
    loop = linear_loop(nominal, controller, 1)
    with pytest.raises(ValueError, match="no torque limit"):
        linear_runs(nominal, controller, loop, ((1.0, 0.0),), 200)
