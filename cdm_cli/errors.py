"""One exception hierarchy; the CLI maps each class to an exit code in one place."""


class CdmError(Exception):
    """Base class: a message written for the user, and the exit code it implies."""

    exit_code = 2


class SpecError(CdmError):
    """A spec file or a command-line value is unreadable or invalid (exit 2)."""

    exit_code = 2


class ArgumentError(SpecError):
    """A bad argument of an API function (exit 2). `argument` is its name in the API, so that the
    command line can name its own option instead: `param 'Jm': ...` in Python, `--param Jm: ...`
    on the command line."""

    def __init__(self, argument: str, value: object, reason: str):
        self.argument, self.value, self.reason = argument, value, reason
        super().__init__(f"{argument} {value!r}: {reason}")


class InfeasibleDesign(CdmError):
    """No design exists for the request, e.g. q below the bound of eq. (34) (exit 3)."""

    exit_code = 3


class VerificationError(CdmError):
    """A computed design fails its own consistency check: a bug, never a user error (exit 4)."""

    exit_code = 4
