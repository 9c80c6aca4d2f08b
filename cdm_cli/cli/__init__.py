"""The `cdm` command line (Typer): one module per command group; each command parses its
arguments, calls the API and renders the result.

`common` builds the app and holds what the commands share (output options, error
handling, writing); each group module lists its commands in COMMANDS, registered
here in the order `cdm --help` shows them. Only typer is imported at start-up:
every command imports the numerics it needs when it runs, so that `cdm --help`
and shell completion start fast.
"""

from . import identify, loop, poly, reproduce, simulate, twomass
from .common import add_commands, build_app

app = build_app()
for _group in (twomass, identify, loop, poly, reproduce, simulate):
    add_commands(app, _group.COMMANDS)

__all__ = ["app"]
