"""`export` (``cdm export``): the sampled controller as C99 or Python source, with test vectors.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
from dataclasses import dataclass
from numbers import Real
from typing import TYPE_CHECKING, Any

from ..errors import ArgumentError, SpecError
from ._shared import SpecSource, _design_spec, _is_yaml_text, _json_data, design_of

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    from ..core.drive.sampled_controller import SampledController
    from ..core.drive.sampled_simulation import SampledTrace
    from ..core.drive.twomass import TwoMassDesign
    from ..spec import DesignSpec
    from .simulation import SimulationReport

LANGUAGES = ("c", "python")
VECTOR_COLUMNS = ("reference", "motor_speed", "torque")
PEAK_SAMPLES = 50_000  # the longest run that looks for the linear loop's peak command
SATURATING_FACTOR = 2.0  # the vectors' reference asks this many times the torque limit of the linear loop


@dataclass(frozen=True)
class ExportReport:
    """The generated code and, with test vectors, the run of `cdm simulate --sample-time` they come from.

    Attributes
    ----------
    spec : DesignSpec
        The validated spec.
    controller : SampledController
        The sampled controller written out: gains, sample time, limit, anti-windup.
    language : {'c', 'python'}
    prefix : str
        The C names' prefix (``<prefix>_state``, ``<prefix>_init``, ``<prefix>_step``).
    single : bool
        C in float instead of double.
    code : str
        The source file.
    spec_sha256 : str
        The hash the opening comment gives, of the spec file as read (or of YAML text, or of
        the spec's canonical JSON for a mapping).
    computation_delay : int
        Samples from measurement to application the loop was checked with.
    stable, largest_pole_magnitude : bool, float
        Whether the linear sampled loop on the drive as built (delays included) is stable, and
        its largest closed-loop |z|.
    vectors : SimulationReport or None
        The run whose samples are the test vectors (a reference step that reaches the torque
        limit, then a load step): ``simulate(spec, reference=..., load_torque=..., sample_time=...)``.
    """

    spec: DesignSpec
    controller: SampledController
    language: str
    prefix: str
    single: bool
    code: str
    spec_sha256: str
    computation_delay: int
    stable: bool = True
    largest_pole_magnitude: float = 0.0
    vectors: SimulationReport | None = None

    @property
    def problems(self) -> tuple[str, ...]:
        """Why the command exits 1: the sampled loop is unstable on the drive as built."""
        if not self.stable:
            return (
                f"the sampled loop on the drive as built is unstable with this controller: a closed-loop "
                f"pole has |z| = {self.largest_pole_magnitude:.6g}",
            )
        return () if self.vectors is None else self.vectors.problems

    def vectors_csv(self) -> str:
        """reference,motor_speed,torque: one row per sample, each number to 17 digits (read back exactly)."""
        if self.vectors is None:
            raise ArgumentError("no test vectors: call export with {test_vectors} True", "test_vectors")
        trace = _sampled_trace(self.vectors)
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(VECTOR_COLUMNS)
        writer.writerows(
            (repr(float(r)), repr(float(y)), repr(float(u)))
            for r, y, u in zip(trace.reference, trace.measured_speed, trace.torque_command)
        )
        return buffer.getvalue()

    def test_driver(self, header: str) -> str:
        """A C program that includes `header` (this code's file name), runs it on the vectors and exits 0
        when every torque is within 1e-12 (float: 1e-5) of the vectors' peak (`--test-driver`)."""
        from ..core.drive.codegen import c_test_driver
        from ..errors import CdmError

        if self.language != "c":
            raise ArgumentError("{test_driver} is a C program: give {language} c", "test_driver", "language")
        try:
            return c_test_driver(self.prefix, header, self.single)
        except CdmError as exc:
            raise ArgumentError(f"{{test_driver}}: {exc}", "test_driver") from None

    def to_dict(self) -> dict[str, Any]:
        """What was exported: origin, the gains in their three forms, limits and the vectors' scenario."""
        c = self.controller
        data: dict[str, Any] = {
            "name": self.spec.name,
            "spec_sha256": self.spec_sha256,
            "language": self.language,
            "prefix": self.prefix if self.language == "c" else None,
            "real": "float" if self.single else "double",
            "sample_time_s": c.sample_time_s,
            "computation_delay_samples": self.computation_delay,
            "discretization": "tustin",
            "gains": {
                "continuous": {"Ki": c.Ki, "Kp": c.Kp, "Kd": c.Kd, "Td": c.Td},
                "parallel": c.parallel_form(),
                "discrete": {k.name: k.value for k in c.constants()},
            },
            "torque_max": c.torque_max,
            "anti_windup": c.anti_windup if c.limited else None,
            "tracking_time_s": c.tracking_time if c.limited and c.anti_windup == "back-calculation" else None,
            "stable": self.stable,
            "largest_pole_magnitude": self.largest_pole_magnitude,
        }
        if self.vectors is not None:
            scenario = self.vectors.run.scenario
            data["vectors"] = {
                "samples": int(self.vectors.run.trace.t.size),
                "reference": scenario.reference,
                "load_torque": scenario.load_torque,
                "load_at_s": self.vectors.run.trace.load_at_s,
                "saturated": bool(self.vectors.run.trace.saturated.any()),
                "stable": self.vectors.stable,
            }
        return _json_data(data)


def _text_and_hash(spec: SpecSource) -> tuple[SpecSource, str, str]:
    """(the spec to load, its sha256, what was hashed): a file is read once, and its bytes hashed."""
    from ..spec import DesignSpec, SpecText

    if isinstance(spec, SpecText):
        return spec, hashlib.sha256(spec.text.encode("utf-8")).hexdigest(), "the spec's text"
    if isinstance(spec, str) and _is_yaml_text(spec):
        return spec, hashlib.sha256(spec.encode("utf-8")).hexdigest(), "the spec's text"
    if isinstance(spec, (str, os.PathLike)):
        from pathlib import Path

        text = SpecText.read(Path(spec))
        return text, hashlib.sha256(text.text.encode("utf-8")).hexdigest(), "the spec file"
    loaded = spec if isinstance(spec, DesignSpec) else _design_spec(spec)[0]
    canonical = json.dumps(loaded.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return loaded, hashlib.sha256(canonical.encode("utf-8")).hexdigest(), "the spec's canonical JSON"


def _vector_scenario(
    loaded: DesignSpec, design: TwoMassDesign, sample_time: float, computation_delay: int, reference: float | None
) -> tuple[float, float]:
    """(reference, load torque) of the vectors: a reference that asks SATURATING_FACTOR times the torque
    limit of the linear loop (3 significant digits), and the spec's load torque, below the limit."""
    from .simulation import simulate

    limit = loaded.actuator.torque_max
    load = float(loaded.disturbance.load_torque)
    if limit is not None and abs(load) >= limit:
        load = 0.5 * limit if load > 0 else -0.5 * limit
    if reference is not None:
        return reference, load
    if limit is None:
        return 1.0, load
    # The command peaks early in the step: ten tau (the design's time scale) hold it, at most
    # PEAK_SAMPLES samples and at least 200.
    horizon = max(min(10.0 * design.tau_physical_s, PEAK_SAMPLES * sample_time), 200 * sample_time)
    linear = simulate(
        loaded,
        reference=1.0,
        load_torque=0.0,
        limit=False,
        sample_time=sample_time,
        computation_delay=computation_delay,
        duration=horizon,
    )
    peak = float(abs(_sampled_trace(linear).torque_command).max())
    if not (peak > 0 and math.isfinite(SATURATING_FACTOR * limit / peak)):
        return 1.0, load
    return float(f"{SATURATING_FACTOR * limit / peak:.3g}"), load


def _sampled_trace(report: SimulationReport) -> SampledTrace:
    """The trace of a run simulated with a sample time: the sampled controller's, with its samples."""
    from ..core.drive.sampled_simulation import SampledTrace

    trace = report.run.trace
    assert isinstance(trace, SampledTrace)  # simulate with a sample time runs the sampled controller
    return trace


def _check_export_arguments(language: str, name: str, single: bool, sample_time: Any, reference: float | None) -> float:
    """The language, C prefix, precision and reference checked; the sample time as a positive float."""
    from ..core.drive.codegen import check_prefix
    from ..errors import CdmError
    from .simulation import _at_least

    if language not in LANGUAGES:
        raise ArgumentError(f"{{language}} {language!r}: expected c or python", "language")
    try:
        check_prefix(name)
    except CdmError as exc:
        raise ArgumentError(f"{{name}}: {exc}", "name") from None
    if single and language != "c":
        raise ArgumentError("{single} (float) is for C; Python floats are doubles", "single", "language")
    if sample_time is None:
        raise ArgumentError("{sample_time} is required", "sample_time")
    checked_time = _at_least("sample_time", sample_time)
    assert checked_time is not None
    if reference is not None and (
        isinstance(reference, bool) or not isinstance(reference, Real) or not abs(reference) < float("inf")
    ):
        raise ArgumentError(f"{{reference}} must be a finite number, got {reference!r}", "reference")
    return checked_time


def _physical_design(source: Any) -> tuple[Any, Any]:
    """(the spec, its design), refused for a normalized plant, whose time, speed and torque have no units."""
    loaded, _ = _design_spec(source)
    design, _ = design_of(loaded)
    if design.plant.normalized:
        raise SpecError(
            "the spec gives the normalized plant (q alone), whose time, speed and torque have no "
            "units; firmware needs the physical drive: give Jm, Jl, Ks (or Jm or J with omega_a, "
            "omega_r)"
        )
    return loaded, design


def _vectors(
    loaded: Any,
    design: Any,
    sample_time: float,
    delay: int,
    reference: float | None,
    mode: str,
    tracking_time: float | None,
) -> Any:
    """The test vectors' run: `simulate --sample-time` of the exported program."""
    from .simulation import simulate

    speed, load = _vector_scenario(loaded, design, sample_time, delay, reference)
    try:
        return simulate(
            loaded,
            reference=speed,
            load_torque=load,
            sample_time=sample_time,
            computation_delay=delay,
            anti_windup=mode,
            tracking_time=tracking_time,
        )
    except ArgumentError as exc:  # its arguments are not export's: say what was run
        raise ArgumentError(
            f"{{test_vectors}}: their run, simulate(reference={speed!r}, load_torque={load!r}, "
            f"sample_time={sample_time!r}), is refused: {exc}",
            "test_vectors",
        ) from None


def export(
    spec: SpecSource,
    *,
    sample_time: float,
    language: str = "c",
    name: str = "cdm_speed",
    single: bool = False,
    computation_delay: int | None = None,
    anti_windup: str = "clamp",
    tracking_time: float | None = None,
    reference: float | None = None,
    test_vectors: bool = True,
) -> ExportReport:
    """The spec's controller, sampled, as source code (``cdm export``).

    The code runs the program of `cdm simulate --sample-time` (Tustin discretization of the
    m-IPD controller, torque limit on the command, anti-windup, derivative filter) in the same
    arithmetic and order, so that its output matches the simulated commands sample for sample.

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec
        The design spec; its torque limit (``actuator.torque_max``) goes into the code.
    sample_time : float
        The controller's sample time, s.
    language : {'c', 'python'}
        A C99 header (``<name>_state``, ``<name>_init``, ``<name>_step``) or a Python module
        with ``class Controller`` (``reset()``, ``step(reference, motor_speed)``).
    name : str
        The C prefix, a C identifier; default ``cdm_speed``.
    single : bool
        C in float (literals f-suffixed) instead of double.
    computation_delay : int, optional
        Samples from measurement to application, for the vectors' run and the stability check;
        default the spec's ``sampling.computation_delay``, else 1.
    anti_windup : {'clamp', 'back-calculation', 'none'}
    tracking_time : float, optional
        Back-calculation's tracking time, s; default sqrt(Kd/Ki).
    reference : float, optional
        The vectors' speed step, rad/s; default the step that asks twice the torque limit of the
        linear loop (3 digits), or 1 without a limit or with an unstable loop.
    test_vectors : bool
        Also run the vectors' simulation (``vectors`` and ``vectors_csv()``).

    Returns
    -------
    ExportReport

    Raises
    ------
    ArgumentError
        A bad language, name, sample time, computation delay or anti-windup.
    SpecError
        A bad spec, or a normalized one (q alone: firmware needs physical units).

    References
    ----------
    Paper 000 [000]_: the m-IPD controller (15)-(18).

    Examples
    --------
    >>> from cdm_cli import export
    >>> spec = {"plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2}, "actuator": {"torque_max": 5.0}}
    >>> report = export(spec, sample_time=1e-4, language="python", test_vectors=False)
    >>> "class Controller:" in report.code
    True
    """
    from .. import __version__
    from ..core.drive.codegen import Provenance, c_header, python_module
    from .sampled import check_sampled_arguments, sampled_controller, spec_computation_delay

    sample_time = _check_export_arguments(language, name, single, sample_time, reference)
    mode = check_sampled_arguments(None, None, computation_delay, anti_windup, tracking_time)
    source, digest, hashed = _text_and_hash(spec)
    loaded, design = _physical_design(source)
    delay = spec_computation_delay(loaded, computation_delay)
    controller = sampled_controller(design, sample_time, loaded.actuator.torque_max, mode, tracking_time)
    provenance = Provenance(loaded.name, digest, hashed, __version__, delay, design.controller)
    code = c_header(controller, provenance, name, single) if language == "c" else python_module(controller, provenance)
    from ..core.drive.sampled_simulation import sampled_loop_stable

    stable, largest = sampled_loop_stable(loaded.to_drive(), controller, delay)
    # an unstable loop has no torque "to reach the limit": its vectors take a unit step
    vectors = (
        _vectors(loaded, design, sample_time, delay, reference if stable or reference else 1.0, mode, tracking_time)
        if test_vectors
        else None
    )
    return ExportReport(loaded, controller, language, name, single, code, digest, delay, stable, largest, vectors)
