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

_ERRORS = ("CdmError", "SpecError", "ArgumentError", "InfeasibleDesign", "VerificationError")

if TYPE_CHECKING:  # pragma: no cover
    from .api import *  # noqa: F403 - the names of cdm_cli.api.__all__, the one list of them
    from .errors import ArgumentError as ArgumentError
    from .errors import CdmError as CdmError
    from .errors import InfeasibleDesign as InfeasibleDesign
    from .errors import SpecError as SpecError
    from .errors import VerificationError as VerificationError


def _api_names() -> tuple[str, ...]:
    from .api import __all__ as names  # the one list of the API's names

    return tuple(names)


def __getattr__(name: str):
    # `__all__` too is made here, from cdm_cli.api.__all__, on first use.
    if name == "__all__":
        value = [*_api_names(), *_ERRORS, "__version__"]
    elif name in _ERRORS:
        from . import errors

        value = getattr(errors, name)
    elif not name.startswith("__") and name in _api_names():
        from . import api

        value = getattr(api, name)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # later lookups skip this hook
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__getattr__("__all__")))
