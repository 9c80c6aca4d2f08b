"""The Typer app as a Click command, for the generated command-line reference of the docs site
(mkdocs-click reads `command`), so that the reference is `--help` itself and cannot drift."""

import typer

from . import app

command = typer.main.get_command(app)
