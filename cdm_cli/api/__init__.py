"""The Python API of cdm: one function per command, each returning a frozen report.

Every function makes the same calls as its command, so ``report.to_dict()`` is
exactly what ``cdm COMMAND ... --format json`` prints (parsed), and
``report.to_control()`` gives the loop as python-control ``TransferFunction``
objects. numpy, pydantic and python-control are imported inside the functions
that need them, so that ``import cdm_cli`` costs the command line's start-up
nothing.

The functions live in modules by command group, and all are imported here:
`cdm_cli.api.drive` (design, sweep_q, sweep_q_blocks, tune, vary),
`cdm_cli.api.general` (solve, loop, vary_loop), `cdm_cli.api.poly`
(analyze, target, diagram, responses, gamma1_search, sensitivity),
`cdm_cli.api.simulation` (simulate), `cdm_cli.api.identification` (identify)
and `cdm_cli.api.reproduction` (reproduce);
`cdm_cli.api._shared` holds load_spec and what the commands share (the
reading of a spec, the checks of arguments, the bounds such as MAX_ORDER),
`cdm_cli.api._systems` the python-control objects of ``to_control()``.

Units: a physical spec (Jm, Jl, Ks) gives times in s and frequencies in rad/s;
a normalized one (q alone) is in the normalized time t* = w_a t of (13), where
w_a = 1. Polynomial coefficients are listed highest power first, ratio lists
gamma_1 first.

Errors: every function raises `cdm_cli.errors.CdmError` subclasses only, for a
bad spec or argument `SpecError`, for a request without a design
`InfeasibleDesign`, and `VerificationError` for a failed internal check.

References
----------
.. [000] Paper 000, "Control of Transient Response via Polynomial
   Method": the two-mass drive (9)-(14), the m-IPD design (15)-(34), the loop
   L (35) and T (36)-(37).
.. [001] Paper 001, "Controller Design for Time Domain
   Specifications": the two-parameter configuration and P = Ac Ap + Bc Bp (1),
   the reference response (8) and the Diophantine equation (9).
"""

from ._shared import load_spec

# For the command line, not in __all__: standard input read once, the kind of a spec, its schema, its text.
from ._shared import read_once as read_once
from ._shared import spec_kind_of as spec_kind_of
from ._shared import spec_schema as spec_schema
from ._shared import spec_text as spec_text
from .drive import (
    DesignReport,
    SweepReport,
    TuneReport,
    VaryReport,
    VaryRun,
    VarySetup,
    design,
    sweep_q,
    sweep_q_blocks,
    tune,
    vary,
    vary_blocks,
    vary_plan,
)
from .firmware import ExportReport, export
from .general import LoopReport, LoopVaryReport, SolveReport, loop, solve, vary_loop
from .identification import IdentifyReport, identify
from .poly import (
    AnalysisReport,
    DiagramReport,
    Gamma1Report,
    ResponsesReport,
    SensitivityReport,
    TargetReport,
    analyze,
    diagram,
    gamma1_search,
    responses,
    sensitivity,
    target,
)
from .reproduction import ReproductionReport, reproduce
from .simulation import SimulationReport, simulate

# The one list of the API's names: `cdm_cli` exports these, loading them on first use.
__all__ = [
    "load_spec",
    "design",
    "sweep_q",
    "sweep_q_blocks",
    "tune",
    "vary",
    "vary_plan",
    "vary_blocks",
    "vary_loop",
    "solve",
    "loop",
    "analyze",
    "target",
    "diagram",
    "responses",
    "gamma1_search",
    "sensitivity",
    "simulate",
    "identify",
    "reproduce",
    "DesignReport",
    "SweepReport",
    "TuneReport",
    "VaryReport",
    "VarySetup",
    "VaryRun",
    "LoopVaryReport",
    "SolveReport",
    "LoopReport",
    "AnalysisReport",
    "TargetReport",
    "DiagramReport",
    "ResponsesReport",
    "Gamma1Report",
    "SensitivityReport",
    "SimulationReport",
    "IdentifyReport",
    "ReproductionReport",
    "export",
    "ExportReport",
]
