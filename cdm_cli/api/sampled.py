"""The sampled controller on the drive as built, shared by `simulate --sample-time` and `export`.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral, Real
from typing import TYPE_CHECKING, Any

from ..errors import ArgumentError

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    from ..core.drive.as_built import DrivePlant
    from ..core.drive.as_built_response import Run
    from ..core.drive.assessment import Check, Requirements
    from ..core.drive.sampled_controller import SampledController
    from ..core.drive.sampled_loop import SampledActual
    from ..core.drive.simulate import Scenario
    from ..core.drive.twomass import TwoMassDesign
    from ..spec import DesignSpec

DEFAULT_COMPUTATION_DELAY = 1  # samples: the command computed from y[k] is applied at k + 1
MAX_COMPUTATION_DELAY = 1000


@dataclass(frozen=True)
class SampledRun:
    """The sampled controller of one run and its loop on the drive as built.

    Attributes
    ----------
    controller : SampledController
        Gains, sample time, torque limit and anti-windup, as `cdm export` writes them.
    computation_delay : int
        Samples from a measurement to the application of its command.
    stable : bool
        Whether the linear sampled loop (without the limit) is stable: every closed-loop pole
        of the sampled drive as built, delays included, inside the unit circle.
    largest_pole_magnitude : float
        The largest |z| of those poles.
    """

    controller: SampledController
    computation_delay: int
    stable: bool
    largest_pole_magnitude: float


def anti_windup_mode(value: Any) -> str:
    """'clamp', 'back-calculation' or 'none'; True is 'clamp' and False 'none' (the older switch)."""
    from ..core.drive.sampled_controller import ANTI_WINDUP_MODES

    if value is True:
        return "clamp"
    if value is False:
        return "none"
    if value not in ANTI_WINDUP_MODES:
        raise ArgumentError(f"{{anti_windup}} {value!r}: expected one of {', '.join(ANTI_WINDUP_MODES)}", "anti_windup")
    return str(value)


def check_computation_delay(value: Any) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, Integral) or not 0 <= int(value) <= MAX_COMPUTATION_DELAY:
        raise ArgumentError(
            f"{{computation_delay}} must be a whole number of samples from 0 to {MAX_COMPUTATION_DELAY}, got {value!r}",
            "computation_delay",
        )
    return int(value)


def check_sampled_arguments(
    step: Any, baseline: Any, computation_delay: Any, anti_windup: Any, tracking_time: Any
) -> str:
    """The arguments that go with a sample time; returns the anti-windup mode."""
    if step is not None:
        raise ArgumentError(
            "{step} and {sample_time}: with a sample time the trace is at the samples; give one", "step", "sample_time"
        )
    if baseline is not None:
        raise ArgumentError(
            "{baseline} is the continuous PI; it is not simulated with {sample_time}", "baseline", "sample_time"
        )
    check_computation_delay(computation_delay)
    mode = anti_windup_mode(anti_windup)
    if tracking_time is not None:
        if (
            isinstance(tracking_time, bool)
            or not isinstance(tracking_time, Real)
            or not 0 < float(tracking_time) < float("inf")
        ):
            raise ArgumentError(
                f"{{tracking_time}} must be a positive finite time, s, got {tracking_time!r}", "tracking_time"
            )
        if mode != "back-calculation":
            raise ArgumentError(
                "{tracking_time} is back-calculation's: give {anti_windup} back-calculation",
                "tracking_time",
                "anti_windup",
            )
    return mode


def spec_computation_delay(loaded: DesignSpec, given: int | None) -> int:
    if given is not None:
        return given
    spec_value = loaded.sampling.computation_delay
    return DEFAULT_COMPUTATION_DELAY if spec_value is None else int(spec_value)


def sampled_controller(
    design: TwoMassDesign, sample_time: float, torque_max: float | None, anti_windup: str, tracking_time: float | None
) -> SampledController:
    from ..core.drive.sampled_controller import SampledController
    from ..errors import CdmError

    try:
        return SampledController.from_gains(design.physical_gains, sample_time, torque_max, anti_windup, tracking_time)
    except CdmError as exc:  # the i-pd's pure derivative has no sampled form
        raise ArgumentError(f"{{sample_time}}: {exc}", "sample_time") from None


def sampled_run(
    loaded: DesignSpec,
    design: TwoMassDesign,
    drive: DrivePlant,
    scenario: Scenario,
    duration: float,
    sample_time: float,
    computation_delay: int | None,
    anti_windup: str,
    tracking_time: float | None,
) -> tuple[Run, SampledRun]:
    """(Run, SampledRun): the sampled controller on the drive as built (core.drive.sampled_simulation)."""
    from ..core.drive.as_built_response import Run, run_metrics
    from ..core.drive.sampled_simulation import sampled_loop_stable, simulate_sampled

    delay = spec_computation_delay(loaded, computation_delay)
    controller = sampled_controller(design, sample_time, scenario.torque_max, anti_windup, tracking_time)
    trace = simulate_sampled(
        drive,
        controller,
        reference=scenario.reference,
        load_torque=scenario.load_torque,
        load_at_s=scenario.load_at_s,
        duration_s=duration,
        computation_delay=delay,
    )
    stable, largest = sampled_loop_stable(drive, controller, delay)
    return Run(drive, scenario, trace, run_metrics(trace, scenario)), SampledRun(controller, delay, stable, largest)


def sampled_as_built(
    loaded: DesignSpec,
    design: TwoMassDesign,
    sample_time: float,
    computation_delay: int | None,
    requirements: Requirements,
    output: str,
) -> tuple[SampledActual, tuple[Check, ...]]:
    """(SampledActual, requirement checks): the exported controller's sampled loop on the drive as built."""
    from ..core.drive.sampled_loop import sampled_actual, sampled_actual_checks

    delay = spec_computation_delay(loaded, computation_delay)
    controller = sampled_controller(design, sample_time, None, "clamp", None)
    actual = sampled_actual(loaded.to_drive(), controller, delay, float(loaded.disturbance.load_torque))
    return actual, tuple(sampled_actual_checks(actual, requirements, output))
