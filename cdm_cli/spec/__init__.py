"""Specs: the YAML loader (`loader`) and the pydantic models of each kind, the design spec of a
two-mass drive (`design`) and the loop spec of any SISO plant (`loop`).

The models know nothing of the command line: their errors say what is wrong with the spec,
and the API or the CLI names its own argument or option where one is at fault.
"""

from .design import (
    ActuatorSpec,
    DesignSpec,
    DisturbanceSpec,
    PlantSpec,
    RequirementsSpec,
    SensorSpec,
    TargetSpec,
    design_schema,
    load_design_spec,
)
from .loader import (
    MAX_DEPTH,
    MAX_SPEC_BYTES,
    MAX_VALUES,
    Marks,
    SpecText,
    parse_yaml,
    read_text,
    source_name,
    spec_kind,
    validate,
)
from .loop import LoopSpec, TransferSpec, check_loop_positions, load_loop_spec

__all__ = [
    "ActuatorSpec",
    "DesignSpec",
    "DisturbanceSpec",
    "PlantSpec",
    "RequirementsSpec",
    "SensorSpec",
    "TargetSpec",
    "design_schema",
    "load_design_spec",
    "MAX_DEPTH",
    "MAX_SPEC_BYTES",
    "MAX_VALUES",
    "Marks",
    "SpecText",
    "parse_yaml",
    "read_text",
    "source_name",
    "spec_kind",
    "validate",
    "LoopSpec",
    "TransferSpec",
    "check_loop_positions",
    "load_loop_spec",
]
