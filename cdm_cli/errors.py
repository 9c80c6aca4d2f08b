"""One exception hierarchy; the CLI maps each class to an exit code in one place."""


class CdmError(Exception):
    """Base class: a message written for the user, and the exit code it implies."""

    exit_code = 2


class SpecError(CdmError):
    """A spec file or a command-line value is unreadable or invalid (exit 2)."""

    exit_code = 2


class ArgumentError(SpecError):
    """A bad argument of an API function (exit 2), its message written with each argument it names
    in braces, so that every caller can spell the names its own way: `duration` in Python,
    `--duration` on the command line (`naming`)."""

    def __init__(self, template: str, *arguments: str):
        self.template, self.arguments = template, arguments
        super().__init__(self.naming(lambda name: name))

    def naming(self, spell) -> str:
        """The message with each argument named by spell(name)."""
        text = self.template
        for name in self.arguments:
            text = text.replace("{" + name + "}", spell(name))
        return text


class InfeasibleDesign(CdmError):
    """No design exists for the request, e.g. q below the bound of eq. (34) (exit 3)."""

    exit_code = 3


class VerificationError(CdmError):
    """A computed design fails its own consistency check: a bug, never a user error (exit 4)."""

    exit_code = 4
