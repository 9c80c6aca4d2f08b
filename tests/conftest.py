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


@pytest.fixture(autouse=True)
def no_leaked_state():
    """Warning filters and mpmath's precision are global: a test that changes them fails here."""
    filters, precision = list(warnings.filters), _precision()
    yield
    assert warnings.filters == filters, "the test left the warning filters changed"
    assert _precision() == precision, "the test left mpmath.mp.dps changed"
