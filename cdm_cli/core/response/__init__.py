"""The step engine: exact step responses of rational transfer functions, and their metrics.

`scalar` evaluates one response (`StepResponse`) and families of it, `batched` many responses
at once (`step_metrics_rows`, and `step_metrics` through it), `grids` reads the metrics off
sampled rows and certifies them between the samples. The definitions are in `scalar`.
"""

from .batched import step_metrics, step_metrics_rows, step_samples
from .grids import SETTLING_BAND
from .scalar import (
    ACCURACY_LIMIT,
    MODAL_TOLERANCE,
    StepMetricRows,
    StepMetrics,
    StepResponse,
    family_peaks,
    family_step_metrics,
    uniform_modes,
    uniform_step_metrics,
)

__all__ = [
    "ACCURACY_LIMIT",
    "MODAL_TOLERANCE",
    "SETTLING_BAND",
    "StepMetricRows",
    "StepMetrics",
    "StepResponse",
    "family_peaks",
    "family_step_metrics",
    "step_metrics",
    "step_metrics_rows",
    "step_samples",
    "uniform_modes",
    "uniform_step_metrics",
]
