"""The `cdm` command line (Typer): one module per command group; each command parses its
arguments, calls the API and renders the result.

`common` builds the app and holds what the commands share (output options, error
handling, writing); each group module lists its commands in COMMANDS, registered
here in the order `cdm --help` shows them. Only typer is imported at start-up:
every command imports the numerics it needs when it runs, so that `cdm --help`
and shell completion start fast.
"""

import os

# One BLAS thread per process unless the user chose otherwise, set before any command imports
# numpy: the numerics work on many small matrices (companions of degree 4 to 30, grids of a few
# thousand samples), where BLAS threads gain nothing and, on a busy machine, cost much waiting;
# the sweep runs two threads of its own (benchmarks/bench_blas_threads.py).
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

from . import drive, export, general, identify, poly, reproduce, simulate  # noqa: E402
from .common import add_commands, build_app  # noqa: E402

app = build_app()
for _group in (drive, identify, general, poly, reproduce, simulate, export):
    add_commands(app, _group.COMMANDS)

__all__ = ["app"]
