"""`simulate` (``cdm simulate``): the design in time on the drive as built, and its report.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from numbers import Real
from typing import TYPE_CHECKING, Any

from ..errors import ArgumentError
from ._shared import SpecSource, _design_spec, _json_data, _real, design_of
from ._systems import _drive_systems

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    from control import TransferFunction

    from ..core.drive.as_built import DrivePlant
    from ..core.drive.as_built_loop import SpeedController
    from ..core.drive.as_built_response import Run
    from ..core.drive.assessment import Check
    from ..core.drive.baseline import PiBaseline
    from ..core.drive.simulate import Scenario, Trace
    from ..core.drive.twomass import TwoMassDesign
    from ..spec import DesignSpec
    from .sampled import SampledRun

Changes = tuple[tuple[str, float], ...]  # (field, relative change) of a varied drive


# -- cdm simulate ---------------------------------------------------------------------------------
MAX_SIMULATION_SAMPLES = 5_000_000  # as the command line: bounded before allocating
MIN_SIMULATION_SAMPLES = 10  # fewer steps than this over the run give no response to speak of
MIN_SAMPLED_SAMPLES = 200  # the default duration of a sampled run spans at least this many samples
UNSETTLED_SHARE = 1e-3  # of the load-step peak: a larger leftover of the reference step is warned of


@dataclass(frozen=True)
class SimulationReport:
    """The design simulated on the drive as built, as ``cdm simulate`` reports it.

    Attributes
    ----------
    spec : DesignSpec
        The validated spec.
    design : TwoMassDesign
        The controller designed for the spec's ideal plant.
    drive : DrivePlant
        The drive as built: damping, friction, torque lag and measurement delay.
    run : Run
        The trace (t, reference, speeds, torques) and its metrics.
    stable : bool
        Whether the loop on the drive as built is stable (exact delay).
    baseline : (PiBaseline, Run) or None
        The PI baseline and its run, when asked for.
    baseline_stable : bool or None
        Whether the PI baseline's loop is stable.
    sampled : SampledRun or None
        With a sample time: the sampled controller (as `cdm export` writes it), its computation
        delay and anti-windup, and the stability of the sampled loop on the drive as built.
    """

    spec: DesignSpec
    design: TwoMassDesign
    drive: DrivePlant
    run: Run
    stable: bool
    baseline: tuple[PiBaseline, Run] | None = None
    baseline_stable: bool | None = None
    sampled: SampledRun | None = None  # with a sample time
    changes: Changes = ()  # of a varied drive: the nominal controller on it
    checks: tuple[Check, ...] = ()  # the spec's target and requirements on this run and the loop as built
    unchecked: tuple[str, ...] = ()  # the spec's time-domain limits a run without a reference step cannot check

    @property
    def problems(self) -> tuple[str, ...]:
        """Why the command exits 1: an unstable loop or PI baseline, or a load the torque limit cannot hold."""
        problems = (
            []
            if self.stable
            else [
                "the m-IPD loop on the drive as built is unstable"
                if self.sampled is None
                else f"the sampled m-IPD loop on the drive as built is unstable: a closed-loop pole has "
                f"|z| = {self.sampled.largest_pole_magnitude:.6g}"
            ]
        )
        if self.baseline is not None and not self.baseline_stable:
            problems.append(f"the PI baseline (alpha = {self.baseline[0].alpha:g} rad/s) is unstable on this drive")
        failed = [c.name for c in self.checks if not c.met]
        if failed:
            problems.append(f"the simulated run on the drive as built misses {', '.join(failed)} of the spec")
        scenario = self.run.scenario
        if (
            scenario.torque_max is not None
            and scenario.load_torque
            and abs(scenario.load_torque) >= scenario.torque_max
        ):
            problems.append(
                f"the load torque {abs(scenario.load_torque):g} N m is not below the torque limit "
                f"{scenario.torque_max:g} N m: the drive cannot hold the load, and its speed runs away"
            )
        return tuple(problems)

    @property
    def warnings(self) -> tuple[str, ...]:
        """What makes the figures read differently than meant: a load step that comes before the
        reference step has settled, so that the load-step figures (|w - r| after it) include its tail."""
        metrics, scenario = self.run.metrics, self.run.scenario
        notes: tuple[str, ...] = ()
        if self.unchecked:
            notes = (
                f"without a reference step the spec's {', '.join(self.unchecked)} cannot be checked: "
                "give a non-zero --reference",
            )
        if metrics.disturbance is None or not metrics.unsettled_at_load:
            return notes
        peak = max(m.peak_deviation for m in metrics.disturbance.values())
        if not metrics.unsettled_at_load > UNSETTLED_SHARE * peak:
            return notes
        return notes + (
            f"the reference step has not settled when the load torque comes: |w - r| = "
            f"{metrics.unsettled_at_load:.3g} rad/s at {scenario.load_at_s:g} s is "
            f"{100 * metrics.unsettled_at_load / peak:.2g} % of the load-step peak deviation, so the load-step "
            "figures include the reference step's tail; give a later --load-at or a larger --load-torque",
        )

    def to_dict(self, traces: bool = True) -> dict[str, Any]:
        """The JSON of ``cdm simulate -f json``; traces=False leaves the "trace" entries out."""
        return _json_data(self._data("lists" if traces else None))

    def _data(self, traces: str | None) -> dict[str, Any]:
        from ..report.drive import simulation_to_dict

        data = simulation_to_dict(self.spec.name, self.design, self.run, self.baseline, traces)
        data["stable"] = self.stable
        if self.changes:
            data["varied"] = {f"{name}_change_pct": 100 * change for name, change in self.changes}
        data["requirements"] = [{"name": c.name, "limit": c.limit, "value": c.value, "met": c.met} for c in self.checks]
        if self.baseline is not None:
            data["baseline"]["stable"] = self.baseline_stable
        if self.sampled is not None:
            from ..report.drive import sampled_run_to_dict

            sampled_run_to_dict(data, self.sampled, self.run.trace)
        return data

    @property
    def traces(self) -> list[Trace]:
        """The m-IPD's Trace and, with a baseline, the PI's."""
        return [self.run.trace] + ([self.baseline[1].trace] if self.baseline is not None else [])

    def json_blocks(self) -> Any:
        """The text of ``cdm simulate -f json`` a block at a time: the traces are streamed, never
        held as text or as lists (memory that does not grow beyond the trace arrays)."""
        from ..report.drive import simulation_json_blocks

        return simulation_json_blocks(self.to_dict(traces=False), self.traces)

    def csv_blocks(self) -> Any:
        """The text of ``cdm simulate -f csv`` a block at a time."""
        from ..report.drive import simulation_csv_blocks

        return simulation_csv_blocks(self.traces)

    def plot_data(self) -> dict[str, Any]:
        """to_dict with the traces as the arrays themselves (for plots.simulation_figure)."""
        data = self.to_dict(traces=False)
        arrays = self._data("arrays")
        data["trace"] = arrays["trace"]
        if self.baseline is not None:
            data["baseline"]["trace"] = arrays["baseline"]["trace"]
        return data

    def to_control(self) -> dict[str, TransferFunction]:
        """The loop on the drive as built, without the measurement delay (python-control's
        transfer functions have none; ``control.pade`` approximates e^(-s delay_s)).

        Keys: ``plant`` (torque command to motor speed, torque lag included), ``controller``
        (the feedback part), ``loop`` L, ``sensitivity``, ``complementary``, and ``load`` and
        ``drive`` (reference to speed); the torque limit is not in them. With a baseline,
        ``baseline`` maps the same keys for the PI.
        """
        from ..core.drive.as_built_loop import SpeedController

        systems: dict[str, Any] = _drive_systems(self.drive, SpeedController.from_gains(self.design.physical_gains))
        if self.baseline is not None:
            systems["baseline"] = _drive_systems(self.drive, self.baseline[0].controller)
        return systems


def _run(drive: DrivePlant, controller: SpeedController, scenario: Scenario, duration: float, step: float) -> Run:
    """core.drive.as_built_response.run_scenario; where memory runs out, InfeasibleDesign naming the limit."""
    from ..core.drive.as_built_response import run_scenario
    from ..errors import InfeasibleDesign

    try:
        return run_scenario(drive, controller, scenario, duration, step)
    except MemoryError:
        raise InfeasibleDesign(
            f"not enough memory for {duration / step:.0f} samples (the limit is "
            f"{MAX_SIMULATION_SAMPLES}); give a shorter duration or a longer step"
        ) from None


def _at_least(name: str, value: Any, allow_zero: bool = False) -> float | None:
    """None, or a finite number above 0 (at least 0 with allow_zero)."""
    if value is None:
        return None
    number = _real(value)
    if number is None:
        raise ArgumentError(f"{{{name}}} must be a number, got {value!r}", name)
    if not ((0 <= number if allow_zero else 0 < number) and math.isfinite(number)):
        raise ArgumentError(
            f"{{{name}}} must be {'non-negative' if allow_zero else 'positive'} and finite, got {value}", name
        )
    return float(number)


def simulate(
    spec: SpecSource,
    *,
    reference: float = 1.0,
    load_torque: float | None = None,
    load_at: float | None = None,
    torque_max: float | None = None,
    limit: bool = True,
    anti_windup: bool | str = True,
    duration: float | None = None,
    step: float | None = None,
    baseline: str | None = None,
    alpha: float | None = None,
    sample_time: float | None = None,
    computation_delay: int | None = None,
    tracking_time: float | None = None,
    vary: Any | None = None,
) -> SimulationReport:
    """Simulate the spec's design in time on the drive as built (``cdm simulate``).

    The torque command limited before the lag; exact between switchings, each located inside its step.

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec; reference : float
        The design spec, whose ``actual`` drive (cs, bl, torque lag, delay) is simulated; the speed step, rad/s.
    load_torque, load_at : float, optional
        Load-torque step, N m, default the spec's ``disturbance.load_torque`` if it gives one, else 0 (none);
        and when it comes, s, default twice the ideal design's settling time plus the time to reach the
        reference at the torque limit.
    torque_max : float, optional; limit : bool
        Motor torque limit, N m, default the spec's ``actuator.torque_max`` (none without); limit False
        ignores the spec's torque limit: the linear loop.
    anti_windup : {'clamp', 'back-calculation', 'none'} or bool; tracking_time : float, optional
        "clamp" (True, the default): the integrator stops while the command is saturated and the error pushes
        it further; "back-calculation": xi' = r - y + (sat(u) - u)/(ki T_t) while saturated; "none" (False):
        plain saturation. T_t, s, default kt/ki for the PI baseline and Kp/Ki for the m-IPD; with
        `sample_time` see core.drive.sampled_controller (default sqrt(Kd/Ki)).
    duration, step : float, optional
        Simulated time, s, default from the design's settling time; sample and integration step, s, a whole
        fraction of the delay, default 1/400 of the resonance period.
    baseline : {None, 'pi'}, alpha : float, optional
        Also simulate the bandwidth-tuned 2DOF PI T = kt r - kp w_m + ki int(r - w_m), kp = 2 alpha J,
        ki = alpha^2 J, kt = alpha J; its bandwidth alpha, rad/s, default the fastest 2 % load settling.
    sample_time : float, optional; computation_delay : int, optional
        The controller as ``cdm export`` writes it (Tustin, its limit and anti-windup), sampled every
        `sample_time` s on the drive as built, exact between samples (held command; the delay exact,
        fractions of a sample included); the trace is then at the samples, with ``measured_speed`` and
        ``torque_command``; not with `step` or `baseline`. Samples from the measurement to the command's
        application, default the spec's ``sampling.computation_delay``, else 1, 0 allowed.
    vary : mapping of str to float, optional
        Relative changes of any fields `vary` takes, e.g. ``{"Jl": 0.2}``: the nominal controllers, changed drive.

    Returns
    -------
    SimulationReport
        ``to_dict()`` is the JSON of ``cdm simulate``; ``problems`` lists why the command exits 1.

    Raises
    ------
    ArgumentError, SpecError, InfeasibleDesign
        A bad argument (a step that does not divide the delay, over 5,000,000 samples, a load step after the
        end); a bad spec; no design, or no memory for the run.

    References
    ----------
    Paper 000 [000]_: m-IPD (15)-(18) on the drive (9), with the losses, lag and delay it leaves out.

    Examples
    --------
    >>> from cdm_cli import simulate
    >>> spec = {"plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2}, "actuator": {"torque_max": 5.0}}
    >>> d = simulate(spec, reference=10.0, load_torque=0.5).to_dict()
    >>> d["stable"], d["scenario"]["torque_max"], d["metrics"]["saturated"], round(d["trace"]["load_speed"][-1], 3)
    (True, 5.0, False, 10.0)
    """
    load_at, torque_max, duration, step, alpha = _check_arguments(
        reference, load_torque, load_at, torque_max, limit, duration, step, baseline, alpha
    )
    sample_time, mode, tracking_time = _check_controller(
        sample_time, step, baseline, computation_delay, anti_windup, tracking_time
    )
    loaded, _ = _design_spec(spec)
    design, _ = design_of(loaded)
    nominal_drive, drive, changes = _drives(loaded, vary)
    h = _step(drive, step) if sample_time is None else sample_time
    load_torque, torque_max = _spec_defaults(loaded, load_torque, torque_max, limit)
    scenario, duration = _scenario(
        design, drive, reference, load_torque, torque_max, mode, load_at, duration, h, sample_time
    )
    if sample_time is not None:
        return _sampled_report(
            loaded, design, drive, scenario, duration, sample_time, computation_delay, mode, tracking_time, changes
        )
    return _continuous_runs(
        loaded, design, nominal_drive, drive, scenario, duration, h, baseline, alpha, changes, tracking_time
    )


def _drives(loaded: DesignSpec, vary: Any) -> tuple[Any, Any, Changes]:
    """(the spec's drive as built, the drive simulated: that one with the changes of `vary`, the changes)."""
    nominal_drive = drive = loaded.to_drive()
    changes = _changes(vary)
    if changes:
        drive = _varied_drive(loaded, changes)
    return nominal_drive, drive, changes


def _sampled_report(
    loaded: Any,
    design: Any,
    drive: Any,
    scenario: Any,
    duration: float,
    sample_time: float,
    computation_delay: int | None,
    mode: str,
    tracking_time: float | None,
    changes: Changes,
) -> SimulationReport:
    """The sampled controller's run, as `cdm export` writes it, on the drive as built."""
    from .sampled import sampled_run

    # the sampled controller's own anti-windup modes (core.drive.sampled_controller) replace the scenario's
    held = dataclasses.replace(scenario, anti_windup=mode != "none")
    run, sampled = sampled_run(
        loaded, design, drive, held, duration, sample_time, computation_delay, mode, tracking_time
    )
    return SimulationReport(loaded, design, drive, run, sampled.stable, sampled=sampled, changes=changes)


def _continuous_runs(
    loaded: Any,
    design: Any,
    nominal_drive: Any,
    drive: Any,
    scenario: Any,
    duration: float,
    h: float,
    baseline: str | None,
    alpha: float | None,
    changes: Changes,
    tracking_time: float | None,
) -> SimulationReport:
    """The m-IPD run on the drive and, with the PI baseline, the PI's run beside it; back-calculation
    tracks with `tracking_time`, else each controller's default (core.drive.simulate)."""
    from ..core.drive.as_built_loop import SpeedController, actual_margins
    from ..core.drive.baseline import fastest_alpha, given_alpha
    from ..core.drive.simulate import default_tracking_time

    def tracked(ctrl: SpeedController) -> Any:
        if scenario.torque_max is None or scenario.anti_windup != "back-calculation":
            return scenario
        return dataclasses.replace(
            scenario, tracking_time_s=tracking_time if tracking_time is not None else default_tracking_time(ctrl)
        )

    controller = SpeedController.from_gains(design.physical_gains)
    run = _run(drive, controller, tracked(controller), duration, h)
    stable = actual_margins(drive, controller).stable
    checks, unchecked = _run_checks(loaded, drive, controller, run)
    if baseline is None:
        return SimulationReport(loaded, design, drive, run, stable, changes=changes, checks=checks, unchecked=unchecked)
    # The PI is tuned for the nominal drive, as the m-IPD is designed for it.
    chosen = given_alpha(nominal_drive, alpha) if alpha is not None else fastest_alpha(nominal_drive)
    pi_run = _run(drive, chosen.controller, tracked(chosen.controller), duration, h)
    return SimulationReport(
        loaded,
        design,
        drive,
        run,
        stable,
        (chosen, pi_run),
        actual_margins(drive, chosen.controller).stable,
        changes=changes,
        checks=checks,
        unchecked=unchecked,
    )


def _check_arguments(
    reference: Any,
    load_torque: Any,
    load_at: Any,
    torque_max: Any,
    limit: bool,
    duration: Any,
    step: Any,
    baseline: str | None,
    alpha: Any,
) -> tuple[float | None, ...]:
    """The arguments of `simulate` that need no spec, checked: numbers, the baseline and its
    bandwidth, one limit. Returns (load_at, torque_max, duration, step, alpha) as floats or None."""
    load_at = _at_least("load_at", load_at, allow_zero=True)
    torque_max, duration = _at_least("torque_max", torque_max), _at_least("duration", duration)
    step, alpha = _at_least("step", step), _at_least("alpha", alpha)
    for name, value in (("reference", reference), ("load_torque", load_torque)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, Real)):
            raise ArgumentError(f"{{{name}}} must be a number, got {value!r}", name)
    if not math.isfinite(reference) or (load_torque is not None and not math.isfinite(load_torque)):
        raise ArgumentError("{reference} and {load_torque} must be finite", "reference", "load_torque")
    if baseline not in (None, "pi"):
        raise ArgumentError(f"{{baseline}} {baseline!r}: expected 'pi' or None", "baseline")
    if alpha is not None and baseline is None:
        raise ArgumentError("{alpha} sets the PI baseline's bandwidth: give {baseline} pi too", "alpha", "baseline")
    if not limit and torque_max is not None:
        raise ArgumentError("give {torque_max} or {limit} False, not both", "torque_max", "limit")
    return load_at, torque_max, duration, step, alpha


def _check_controller(
    sample_time: Any,
    step: float | None,
    baseline: str | None,
    computation_delay: Any,
    anti_windup: Any,
    tracking_time: Any,
) -> tuple[float | None, str, float | None]:
    """(the sample time or None, the anti-windup mode, the tracking time or None): the anti-windup
    and the sampled controller's arguments checked; a computation delay refused without a sample time."""
    from ..core.drive.simulate import ANTI_WINDUPS

    if isinstance(anti_windup, bool):
        anti_windup = "clamp" if anti_windup else "none"
    if anti_windup not in ANTI_WINDUPS:
        raise ArgumentError(
            f"{{anti_windup}} {anti_windup!r}: expected one of {', '.join(ANTI_WINDUPS)}", "anti_windup"
        )
    tracking_time = _at_least("tracking_time", tracking_time)
    if tracking_time is not None and anti_windup != "back-calculation":
        raise ArgumentError(
            "{tracking_time} is back-calculation's: give {anti_windup} back-calculation too",
            "tracking_time",
            "anti_windup",
        )
    sample_time = _at_least("sample_time", sample_time)
    if sample_time is not None:
        from .sampled import check_sampled_arguments

        return (
            sample_time,
            check_sampled_arguments(step, baseline, computation_delay, anti_windup, tracking_time),
            tracking_time,
        )
    if computation_delay is not None:
        raise ArgumentError(
            "{computation_delay} applies to the sampled controller: give {sample_time} too",
            "computation_delay",
            "sample_time",
        )
    return None, anti_windup, tracking_time


def _step(drive: Any, step: float | None) -> float:
    """The sample step: the given one, or the default; the delay must be a whole number of steps."""
    from ..core.drive.simulate import default_step, delay_steps

    h = default_step(drive) if step is None else step
    if drive.delay_s > 0:
        try:
            delay_steps(drive.delay_s, h)
        except ValueError as exc:
            raise ArgumentError(f"{{step}} {h:g}: {exc}", "step") from None
    return h


def _spec_defaults(
    loaded: Any, load_torque: float | None, torque_max: float | None, limit: bool
) -> tuple[float, float | None]:
    """The load torque and the torque limit, the spec's where the arguments give none."""
    if load_torque is None:
        load_torque = loaded.disturbance.load_torque if "disturbance" in loaded.model_fields_set else 0.0
    if torque_max is None and limit:
        torque_max = loaded.actuator.torque_max
    return load_torque, torque_max


def _scenario(
    design: Any,
    drive: Any,
    reference: float,
    load_torque: float,
    torque_max: float | None,
    anti_windup: str,
    load_at: float | None,
    duration: float | None,
    h: float,
    sample_time: float | None,
) -> tuple[Any, float]:
    """(the Scenario, its duration): the load step at the time given or derived, within the run."""
    from ..core.drive.simulate import Scenario

    load_at, duration = _timing(design, drive, reference, load_torque, torque_max, load_at, duration, h, sample_time)
    if load_torque and load_at >= duration:
        raise ArgumentError(f"{{load_at}} {load_at:g} s lies beyond the simulated {duration:g} s", "load_at")
    return Scenario(
        reference=reference, load_torque=load_torque, load_at_s=load_at, torque_max=torque_max, anti_windup=anti_windup
    ), duration


def _timing(
    design: Any,
    drive: Any,
    reference: float,
    load_torque: float,
    torque_max: float | None,
    load_at: float | None,
    duration: float | None,
    h: float,
    sample_time: float | None,
) -> tuple[float, float]:
    """(load_at, duration): the given ones, or derived from the ideal design's settling time plus
    the time to reach the reference at the torque limit (and, sampled, MIN_SAMPLED_SAMPLES samples);
    the number of samples bounded."""
    from ..core.drive.assessment import assess_design

    ideal = assess_design(design)
    settle = max((m.settling_time_s for m in (ideal.load, ideal.drive) if m), default=design.tau_physical_s * 10)
    if torque_max is not None:  # at the limit the drive accelerates at torque_max / J at most
        settle += (drive.Jm + drive.Jl) * abs(reference) / torque_max
    if load_at is None:
        load_at = 2.0 * settle if load_torque else 0.0
        if duration is not None and load_at >= duration:
            load_at = duration / 2  # a shorter run still shows the load step
    derived = duration is None
    if derived:
        duration = (load_at + 2.0 * settle) if load_torque else 3.0 * settle
        if sample_time is not None:  # a slow sample time is a time scale of the loop too
            duration = max(duration, MIN_SAMPLED_SAMPLES * sample_time)
    assert duration is not None
    _check_samples(reference, torque_max, duration, h, derived, "step" if sample_time is None else "sample_time")
    return load_at, duration


def _check_samples(
    reference: float, torque_max: float | None, duration: float, h: float, derived: bool, step_name: str
) -> None:
    """Between MIN_SIMULATION_SAMPLES and MAX_SIMULATION_SAMPLES samples; a derived duration over the
    limit names the torque limit that makes it long."""
    if derived and torque_max is not None and duration / h > MAX_SIMULATION_SAMPLES:
        raise ArgumentError(
            f"the default duration, {duration:g} s with the time to reach the {{reference}} of "
            f"{reference:g} rad/s at the {{torque_max}} of {torque_max:g} N m, is "
            f"{duration / h:.3g} samples at a step of {h:g} s, above the limit of "
            f"{MAX_SIMULATION_SAMPLES}; give a larger torque limit or a {{duration}}",
            "reference",
            "torque_max",
            "duration",
        )
    if duration / h > MAX_SIMULATION_SAMPLES:
        raise ArgumentError(
            f"{{duration}} {duration:g} s at a step of {h:g} s is {duration / h:.3g} samples, "
            f"above the limit of {MAX_SIMULATION_SAMPLES}",
            "duration",
        )
    if not duration / h >= MIN_SIMULATION_SAMPLES:
        raise ArgumentError(
            f"{{duration}} {duration:g} s at a {{{step_name}}} of {h:g} s is {duration / h:.3g} "
            f"samples; give at least {MIN_SIMULATION_SAMPLES}",
            "duration",
            step_name,
        )


def _changes(vary: Any) -> Changes:
    """((field, relative change), ...) from a mapping of field names to changes above -100 %."""
    if vary is None:
        return ()
    if not hasattr(vary, "items"):
        raise ArgumentError(
            f"{{vary}} {vary!r}: expected a mapping of fields to relative changes, e.g. {{'Jl': 0.2}}", "vary"
        )
    out = []
    for name, change in vary.items():
        number = _real(change)
        if number is None or not -1.0 < number < math.inf:
            raise ArgumentError(
                f"{{vary}} {name}: a relative change must be a number above -1 (-100 %), got {change!r}", "vary"
            )
        out.append((str(name), float(number)))
    return tuple(out)


def _varied_drive(loaded: DesignSpec, changes: Changes) -> DrivePlant:
    """The spec's drive as built with the changes (any field of `cdm vary`), checked as vary checks them."""
    from ..core.drive.vary import ParameterChange
    from .drive import _check_changes, _nominal_drive

    nominal = _nominal_drive(loaded)
    _check_changes(nominal, [ParameterChange(name, change, change) for name, change in changes], "vary")
    try:
        varied: DrivePlant = nominal.drive({name: 1.0 + change for name, change in changes})
        return varied
    except ValueError as why:
        shown = ", ".join(f"{name} {100 * change:+.4g} %" for name, change in changes)
        raise ArgumentError(f"{{vary}} {shown}: {why}", "vary") from None


def _run_checks(
    loaded: DesignSpec, drive: DrivePlant, controller: Any, run: Any
) -> tuple[tuple[Check, ...], tuple[str, ...]]:
    """The spec's target and requirements on the run: overshoot, settling and rise time of the
    target output from the simulated reference step (torque limit included), the margins from the
    loop as built (delay exact). Without a reference step the time-domain ones are not checked
    (their names are returned beside the checks)."""
    from ..core.drive.as_built_response import assess_actual
    from ..core.drive.assessment import loop_requirement_checks, target_rise_check

    target = loaded.to_target()
    output = target.output if target else "load"
    metrics = getattr(run.metrics, output)
    margins = assess_actual(drive, controller, responses=False).margins
    checks = loop_requirement_checks(loaded.to_requirements(), metrics, margins)
    timed = ("overshoot_max_pct", "settling_time_max_s")
    if metrics is None:
        unchecked = tuple(c.name for c in checks if c.name in timed) + (("target.rise_time",) if target else ())
        return tuple(c for c in checks if c.name not in timed), unchecked
    if target is not None:
        checks.append(target_rise_check(target, metrics))
    return tuple(checks), ()
