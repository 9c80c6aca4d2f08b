import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"


@pytest.fixture
def root() -> Path:
    return ROOT


def _precision() -> int:
    mpmath = sys.modules.get("mpmath")
    return mpmath.mp.dps if mpmath is not None else 15  # mpmath's default


@pytest.fixture(scope="session", autouse=True)
def _libraries_imported():
    """Some libraries add warning filters when first imported; import them once, before any test,
    so that the guard below sees only what a test itself changes."""
    import importlib

    for name in ("numpy", "scipy.signal", "scipy.optimize", "scipy.linalg", "matplotlib", "control",
                 "mpmath", "jsonschema", "hypothesis", "pydantic", "yaml", "rich.console"):
        try:
            importlib.import_module(name)
        except ImportError:
            pass
        if name == "matplotlib":
            sys.modules[name].use("Agg")  # as plots.py does; no display is needed
            importlib.import_module("matplotlib.pyplot")


@pytest.fixture(autouse=True)
def no_leaked_state(_libraries_imported):
    """Warning filters and mpmath's precision are global: a test that changes them fails here."""
    filters, precision = list(warnings.filters), _precision()
    yield
    assert warnings.filters == filters, "the test left the warning filters changed"
    assert _precision() == precision, "the test left mpmath.mp.dps changed"
