"""`simulate` (``cdm simulate``): the design in time on the drive as built, and its report.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real
from typing import TYPE_CHECKING, Any, Optional, Union

from ..errors import ArgumentError
from ._shared import SpecSource, _design_spec, _json_data
from ._systems import _drive_systems

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    from control import TransferFunction

    from ..core.drive.as_built import DrivePlant
    from ..core.drive.twomass import TwoMassDesign
    from ..spec import DesignSpec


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

    spec: "DesignSpec"
    design: "TwoMassDesign"
    drive: "DrivePlant"
    run: Any  # core.drive.as_built_response.Run
    stable: bool
    baseline: Optional[tuple[Any, Any]] = None  # (core.drive.baseline.PiBaseline, Run)
    baseline_stable: Optional[bool] = None
    sampled: Optional[Any] = None  # api.sampled.SampledRun, with a sample time
    changes: tuple = ()  # (field, relative change) of a varied drive: the nominal controller on it

    @property
    def problems(self) -> tuple[str, ...]:
        """Why the command exits 1: an unstable loop or PI baseline, or a load the torque limit cannot hold."""
        problems = [] if self.stable else [
            "the m-IPD loop on the drive as built is unstable" if self.sampled is None else
            f"the sampled m-IPD loop on the drive as built is unstable: a closed-loop pole has "
            f"|z| = {self.sampled.largest_pole_magnitude:.6g}"]
        if self.baseline is not None and not self.baseline_stable:
            problems.append(f"the PI baseline (alpha = {self.baseline[0].alpha:g} rad/s) is unstable on this drive")
        scenario = self.run.scenario
        if scenario.torque_max is not None and scenario.load_torque and abs(scenario.load_torque) >= scenario.torque_max:
            problems.append(f"the load torque {abs(scenario.load_torque):g} N m is not below the torque limit "
                            f"{scenario.torque_max:g} N m: the drive cannot hold the load, and its speed runs away")
        return tuple(problems)

    @property
    def warnings(self) -> tuple[str, ...]:
        """What makes the figures read differently than meant: a load step that comes before the
        reference step has settled, so that the load-step figures (|w - r| after it) include its tail."""
        metrics, scenario = self.run.metrics, self.run.scenario
        if metrics.disturbance is None or not metrics.unsettled_at_load:
            return ()
        peak = max(m.peak_deviation for m in metrics.disturbance.values())
        if not metrics.unsettled_at_load > UNSETTLED_SHARE * peak:
            return ()
        return (f"the reference step has not settled when the load torque comes: |w - r| = "
                f"{metrics.unsettled_at_load:.3g} rad/s at {scenario.load_at_s:g} s is "
                f"{100 * metrics.unsettled_at_load / peak:.0f} % of the load-step peak deviation, so the load-step "
                "figures include the reference step's tail; give a later --load-at or a larger --load-torque",)

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm simulate -f json``."""
        from ..report.drive import simulation_to_dict

        data = simulation_to_dict(self.spec.name, self.design, self.run, self.baseline)
        data["stable"] = self.stable
        if self.changes:
            data["varied"] = {f"{name}_change_pct": 100 * change for name, change in self.changes}
        if self.baseline is not None:
            data["baseline"]["stable"] = self.baseline_stable
        if self.sampled is not None:
            from ..report.drive import sampled_run_to_dict

            sampled_run_to_dict(data, self.sampled, self.run.trace)
        return _json_data(data)

    def to_control(self) -> dict[str, "TransferFunction"]:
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


def _at_least(name: str, value: Any, allow_zero: bool = False) -> Optional[float]:
    """None, or a finite number above 0 (at least 0 with allow_zero)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ArgumentError(f"{{{name}}} must be a number, got {value!r}", name)
    if not ((0 <= value if allow_zero else 0 < value) and math.isfinite(value)):
        raise ArgumentError(f"{{{name}}} must be {'non-negative' if allow_zero else 'positive'} and finite, "
                            f"got {value}", name)
    return float(value)


def simulate(spec: SpecSource, *, reference: float = 1.0, load_torque: Optional[float] = None,
             load_at: Optional[float] = None, torque_max: Optional[float] = None, limit: bool = True,
             anti_windup: Union[bool, str] = True, duration: Optional[float] = None, step: Optional[float] = None,
             baseline: Optional[str] = None, alpha: Optional[float] = None,
             sample_time: Optional[float] = None, computation_delay: Optional[int] = None,
             tracking_time: Optional[float] = None, vary: Optional[Any] = None) -> SimulationReport:
    """Simulate the spec's design in time on the drive as built (``cdm simulate``).

    A speed step `reference` at t = 0 and a load-torque step `load_torque` at `load_at`, the
    motor torque limited to +-`torque_max` with clamping anti-windup of the integrator. Fixed
    step: the rational part is discretized exactly, the delay is a whole number of steps with
    a first-order hold of the delayed speed.

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec
        The design spec; its ``actual`` drive (cs, bl, torque lag, delay) is simulated.
    reference : float
        Speed step at t = 0, rad/s.
    load_torque : float, optional
        Load-torque step, N m; default the spec's ``disturbance.load_torque`` if it gives one, else 0 (none).
    load_at : float, optional
        When the load step comes, s; default twice the ideal design's settling time plus the
        time to reach the reference at the torque limit.
    torque_max : float, optional
        Motor torque limit, N m; default the spec's ``actuator.torque_max`` (none without).
    limit : bool
        False ignores the spec's torque limit: the linear loop.
    anti_windup : bool or {'clamp', 'back-calculation', 'none'}
        False: plain saturation, to see the windup. With `sample_time` also by name (True is
        'clamp', False 'none'); see core.drive.sampled_controller.
    duration : float, optional
        Simulated time, s; default from the design's settling time.
    step : float, optional
        Sample and integration step, s; the delay must be a whole number of steps. Default
        1/400 of the resonance period, a whole fraction of the delay.
    baseline : {None, 'pi'}
        Also simulate the bandwidth-tuned 2DOF PI T = kt r - kp w_m + ki int(r - w_m),
        kp = 2 alpha J, ki = alpha^2 J, kt = alpha J.
    alpha : float, optional
        The PI's bandwidth, rad/s; default the fastest 2 % load settling.
    sample_time : float, optional
        Run the controller sampled every `sample_time` s, exactly as ``cdm export`` writes it
        (Tustin, with its torque limit and anti-windup), on the continuous drive as built, exact
        between samples (the command is held; the measurement delay, fractions of a sample
        included, is exact). The trace is then at the samples, with the controller's samples
        ``measured_speed`` and ``torque_command``. Not with `step` or `baseline`.
    computation_delay : int, optional
        With `sample_time`: samples from the measurement to the command's application; default
        the spec's ``sampling.computation_delay``, else 1; 0 allowed.
    tracking_time : float, optional
        With `sample_time` and back-calculation: its tracking time Tt, s; default sqrt(Kd/Ki).
    vary : mapping of str to float, optional
        Relative changes of fields of the drive, e.g. ``{"Jl": 0.2}`` for +20 % load inertia (any
        field `vary` takes): the controllers designed for the nominal drive (and the PI baseline
        tuned for it) run on the changed drive; nothing is designed again.

    Returns
    -------
    SimulationReport
        ``to_dict()`` is the JSON of ``cdm simulate``; ``problems`` lists why the command exits 1.

    Raises
    ------
    ArgumentError
        An argument out of range, a step that does not divide the delay, more than 5,000,000
        samples, or a load step after the end.
    SpecError
        A bad spec.
    InfeasibleDesign
        The spec has no design.

    References
    ----------
    Paper 000 [000]_: the m-IPD controller (15)-(18) on the two-mass drive (9), here with the
    damping, friction, torque lag and delay the paper's design leaves out.

    Examples
    --------
    >>> from cdm_cli import simulate
    >>> spec = {"plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2}, "actuator": {"torque_max": 5.0}}
    >>> data = simulate(spec, reference=10.0, load_torque=0.5).to_dict()
    >>> data["stable"], data["scenario"]["torque_max"], data["metrics"]["saturated"]
    (True, 5.0, False)
    >>> round(data["trace"]["load_speed"][-1], 3)
    10.0
    """
    from ..core.drive.assessment import assess_design
    from ..core.drive.baseline import fastest_alpha, given_alpha
    from ..core.drive.as_built_loop import SpeedController, actual_margins
    from ..core.drive.as_built_response import run_scenario
    from ..core.drive.simulate import Scenario, default_step, delay_steps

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
    sample_time = _at_least("sample_time", sample_time)
    sampled_mode = "clamp"
    if sample_time is not None:
        from .sampled import check_sampled_arguments

        sampled_mode = check_sampled_arguments(step, baseline, computation_delay, anti_windup, tracking_time)
    elif computation_delay is not None or tracking_time is not None:
        raise ArgumentError("{computation_delay} and {tracking_time} apply to the sampled controller: give "
                            "{sample_time} too", "computation_delay", "tracking_time", "sample_time")
    elif not isinstance(anti_windup, bool):
        raise ArgumentError(f"{{anti_windup}} {anti_windup!r}: True or False here; by name with {{sample_time}}",
                            "anti_windup", "sample_time")
    loaded, _ = _design_spec(spec)
    design, _ = loaded.design()
    nominal_drive = drive = loaded.to_drive()
    changes = _changes(vary)
    if changes:
        drive = _varied_drive(loaded, changes)
    h = default_step(drive) if step is None else step
    if sample_time is not None:
        h = sample_time
    elif drive.delay_s > 0:
        try:
            delay_steps(drive.delay_s, h)
        except ValueError as exc:
            raise ArgumentError(f"{{step}} {h:g}: {exc}", "step") from None
    if load_torque is None:
        load_torque = loaded.disturbance.load_torque if "disturbance" in loaded.model_fields_set else 0.0
    if torque_max is None and limit:
        torque_max = loaded.actuator.torque_max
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
    if derived and torque_max is not None and duration / h > MAX_SIMULATION_SAMPLES:
        raise ArgumentError(f"the default duration, {duration:g} s with the time to reach the {{reference}} of "
                            f"{reference:g} rad/s at the {{torque_max}} of {torque_max:g} N m, is "
                            f"{duration / h:.3g} samples at a step of {h:g} s, above the limit of "
                            f"{MAX_SIMULATION_SAMPLES}; give a larger torque limit or a {{duration}}",
                            "reference", "torque_max", "duration")
    if duration / h > MAX_SIMULATION_SAMPLES:
        raise ArgumentError(f"{{duration}} {duration:g} s at a step of {h:g} s is {duration / h:.3g} samples, "
                            f"above the limit of {MAX_SIMULATION_SAMPLES}", "duration")
    if not duration / h >= MIN_SIMULATION_SAMPLES:
        step_name = "step" if sample_time is None else "sample_time"
        raise ArgumentError(f"{{duration}} {duration:g} s at a {{{step_name}}} of {h:g} s is {duration / h:.3g} "
                            f"samples; give at least {MIN_SIMULATION_SAMPLES}", "duration", step_name)
    if load_torque and load_at >= duration:
        raise ArgumentError(f"{{load_at}} {load_at:g} s lies beyond the simulated {duration:g} s", "load_at")

    scenario = Scenario(reference=reference, load_torque=load_torque, load_at_s=load_at,
                        torque_max=torque_max, anti_windup=bool(anti_windup) if sample_time is None else
                        sampled_mode != "none")
    if sample_time is not None:
        from .sampled import sampled_run

        assert duration is not None  # derived above when not given
        run, sampled = sampled_run(loaded, design, drive, scenario, duration, sample_time, computation_delay,
                                   sampled_mode, tracking_time)
        return SimulationReport(loaded, design, drive, run, sampled.stable, sampled=sampled, changes=changes)
    controller = SpeedController.from_gains(design.physical_gains)
    run = run_scenario(drive, controller, scenario, duration, h)
    stable = actual_margins(drive, controller).stable
    if baseline is None:
        return SimulationReport(loaded, design, drive, run, stable, changes=changes)
    # The PI is tuned for the nominal drive, as the m-IPD is designed for it.
    chosen = given_alpha(nominal_drive, alpha) if alpha is not None else fastest_alpha(nominal_drive)
    pi_run = run_scenario(drive, chosen.controller, scenario, duration, h)
    return SimulationReport(loaded, design, drive, run, stable, (chosen, pi_run),
                            actual_margins(drive, chosen.controller).stable, changes=changes)


def _changes(vary: Any) -> tuple:
    """((field, relative change), ...) from a mapping of field names to changes above -100 %."""
    if vary is None:
        return ()
    if not hasattr(vary, "items"):
        raise ArgumentError(f"{{vary}} {vary!r}: expected a mapping of fields to relative changes, e.g. {{'Jl': 0.2}}",
                            "vary")
    out = []
    for name, change in vary.items():
        if isinstance(change, bool) or not isinstance(change, Real) or not -1.0 < change < math.inf:
            raise ArgumentError(f"{{vary}} {name}: a relative change must be a number above -1 (-100 %), got {change!r}",
                                "vary")
        out.append((str(name), float(change)))
    return tuple(out)


def _varied_drive(loaded: "DesignSpec", changes: tuple) -> "DrivePlant":
    """The spec's drive as built with the changes (any field of `cdm vary`), checked as vary checks them."""
    from ..core.drive.vary import ParameterChange
    from .drive import _check_changes, _nominal_drive

    nominal = _nominal_drive(loaded)
    _check_changes(nominal, [ParameterChange(name, change, change) for name, change in changes], "vary")
    try:
        return nominal.drive({name: 1.0 + change for name, change in changes})
    except ValueError as why:
        shown = ", ".join(f"{name} {100 * change:+.4g} %" for name, change in changes)
        raise ArgumentError(f"{{vary}} {shown}: {why}", "vary") from None
