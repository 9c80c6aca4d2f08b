"""The standard streams of a `cdm` process, made safe before any command runs.

- A descriptor 0, 1 or 2 that the caller closed (`<&-`, `>&-`, `2>&-`) gets /dev/null, so that no
  file cdm opens later takes its number (an output opened as descriptor 1 would receive what is
  printed); the stream itself stays closed for cdm: reading standard input or writing standard
  output fails with "it is closed" (exit 2), as a full disk fails with ENOSPC.
- A failed write to standard output is raised as StandardOutputError (an OSError), whoever wrote:
  a command (cli.common.write_output turns it into exit 2), the help or --version, which run
  outside the commands' own error handling (CdmTyper turns it into exit 2 there).
- Standard error is best effort: a message that cannot be written (2>/dev/full, a closed
  terminal) is dropped, and the exit code stays that of the work.

Only a real process is prepared (CdmTyper.__call__); typer's CliRunner brings streams of its own.
"""

from __future__ import annotations

import errno
import io
import os
import sys

CLOSED = "it is closed"  # the reason given for a standard stream the caller closed


class StandardOutputError(OSError):
    """A write to standard output failed: a full disk, a closed descriptor, a reader gone (EPIPE)."""


def _redirect_to_null(fd: int) -> None:
    """Point descriptor `fd` at /dev/null: what is still buffered for it is flushed there at exit."""
    try:
        null = os.open(os.devnull, os.O_RDWR)
        if null != fd:
            os.dup2(null, fd)
            os.close(null)
    except OSError:
        pass


class _Closed(io.TextIOBase):
    """A standard stream whose descriptor the caller closed: every read and write fails."""

    encoding = "utf-8"
    errors = "strict"

    def __init__(self):
        super().__init__()
        self.buffer = self  # read_input reads sys.stdin.buffer

    def _fail(self, *args):
        raise OSError(errno.EBADF, CLOSED)

    read = readline = write = _fail

    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return True


class _Output:
    """sys.stdout, whose write and flush raise StandardOutputError. Whoever reports the failure
    points descriptor 1 at /dev/null (cli.common._stdout_failed), so that the flush at exit cannot
    fail once more (exit 120 and a traceback); not here, since click probes the stream with
    writes whose errors it ignores."""

    def __init__(self, stream):
        self._stream = stream

    @staticmethod
    def _failed(exc: OSError) -> StandardOutputError:
        return StandardOutputError(exc.errno, exc.strerror or str(exc))

    def write(self, text):
        try:
            return self._stream.write(text)
        except StandardOutputError:
            raise
        except OSError as exc:
            raise self._failed(exc) from None

    def writelines(self, lines) -> None:
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except OSError as exc:
            raise self._failed(exc) from None

    def __getattr__(self, name):
        return getattr(self._stream, name)


class _Messages:
    """sys.stderr, best effort: a message that cannot be written is dropped (and descriptor 2 set to
    /dev/null, so that what is buffered drains); never an exception, never another exit code."""

    def __init__(self, stream):
        self._stream = stream

    def _drop(self) -> None:
        _redirect_to_null(2)
        try:
            self._stream.flush()
        except (OSError, ValueError):
            pass

    def write(self, text):
        try:
            return self._stream.write(text)
        except (OSError, ValueError):
            self._drop()
            return len(text)

    def writelines(self, lines) -> None:
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except (OSError, ValueError):
            self._drop()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _is_open(fd: int) -> bool:
    try:
        os.fstat(fd)
        return True
    except OSError:
        return False


def prepare() -> None:
    """Make the three standard streams safe (see the module docstring); once per process."""
    if isinstance(sys.stdout, _Output):
        return
    closed = [fd for fd in (0, 1, 2) if not _is_open(fd)]
    for fd in closed:  # lowest first: each open takes the number just freed
        _redirect_to_null(fd)
    if 0 in closed or sys.stdin is None:
        sys.stdin = _Closed()
    sys.stdout = _Output(_Closed() if 1 in closed or sys.stdout is None else sys.stdout)
    if 2 in closed or sys.stderr is None:
        sys.stderr = open(os.devnull, "w")  # noqa: SIM115 -- the process's stderr, open until exit
    sys.stderr = _Messages(sys.stderr)
