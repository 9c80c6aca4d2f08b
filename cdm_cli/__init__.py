"""cdm: controller design by the Coefficient Diagram Method.

The public Python API, one function per command (see `cdm_cli.api`)::

    import cdm_cli
    report = cdm_cli.design("specs/benchmark-drive.yaml")
    report.to_dict()      # what `cdm design -f json` prints
    report.to_control()   # python-control transfer functions

The names are loaded on first use, so that `cdm --help` and shell completion
do not pay for numpy, pydantic or python-control.
"""


from typing import TYPE_CHECKING

__version__ = "0.1.0"

_API = (
    "load_spec", "design", "sweep_q", "sweep_q_blocks", "tune", "vary", "vary_plan", "vary_blocks", "vary_loop",
    "solve", "loop", "analyze",
    "target", "diagram", "responses", "gamma1_search", "sensitivity", "simulate", "identify", "reproduce",
    "DesignReport", "SweepReport", "TuneReport", "VaryReport", "VarySetup", "VaryRun", "LoopVaryReport", "SolveReport",
    "LoopReport",
    "AnalysisReport", "TargetReport", "DiagramReport", "ResponsesReport", "Gamma1Report", "SensitivityReport",
    "SimulationReport", "IdentifyReport", "ReproductionReport", "export", "ExportReport",
)
_ERRORS = ("CdmError", "SpecError", "ArgumentError", "InfeasibleDesign", "VerificationError")
__all__ = [*_API, *_ERRORS, "__version__"]

if TYPE_CHECKING:  # pragma: no cover
    from .api import (
        AnalysisReport, DesignReport, DiagramReport, ExportReport, Gamma1Report, IdentifyReport, LoopReport,
        LoopVaryReport,
        ReproductionReport, ResponsesReport, SensitivityReport, SimulationReport, SolveReport, SweepReport,
        TargetReport, TuneReport, VaryReport, VaryRun, VarySetup, analyze, design, diagram, export, gamma1_search,
        identify, load_spec, loop, reproduce, responses, sensitivity, simulate, solve, sweep_q, sweep_q_blocks, target,
        tune, vary, vary_blocks, vary_loop, vary_plan,
    )
    from .errors import ArgumentError, CdmError, InfeasibleDesign, SpecError, VerificationError


def __getattr__(name: str):
    if name in _API:
        from . import api as module
    elif name in _ERRORS:
        from . import errors as module
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(module, name)
    globals()[name] = value  # later lookups skip this hook
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
