"""cdm: controller design by the Coefficient Diagram Method."""

__version__ = "0.1.0"
