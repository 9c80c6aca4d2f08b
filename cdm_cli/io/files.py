"""Writing output files so that nothing the user has is lost.

- A regular file (new or existing) is written to a temporary file in the same
  folder and renamed into place, so that it is written whole or not at all. A new
  file gets 0666 & ~umask, as a shell redirection would give it; an existing one
  keeps its mode (and, where permitted, its owner and group). The rename gives
  the name a new inode, so other hard links to the old file keep the old text.
- An existing file that is not a regular file (/dev/null, /dev/stdout, a FIFO)
  is written in place: renaming over it would replace the device by a file. A FIFO
  that no process reads is refused, where opening it would wait for ever.
- A symbolic link the user names is followed, as `>` follows it; inside an output
  folder (reproduce -o DIR) a link is replaced, never followed out of the folder.
- Every failure is a `CdmError` "cannot write FILE: reason" (exit 2), and the
  temporary file is removed, also when a signal that ends the process (ENDING_SIGNALS:
  SIGTERM, SIGINT, SIGHUP, SIGQUIT, ...) arrives mid-write.
- `check_output` runs before any computing: the folder exists and takes a new
  file, the name fits, the path is neither a folder nor one of the inputs.

Imports only the standard library, so that the figures (plots/) and the
command line (cli/common.py) share it.
"""

from __future__ import annotations

import errno
import os
import secrets
import signal
import stat
import sys
from collections.abc import Iterable
from pathlib import Path

from ..errors import CdmError

CHUNK = 1 << 20  # bytes per os.write: a signal is handled between chunks


def _ending_signals() -> frozenset[int]:
    """The signals whose default action ends the process and that a handler can catch, as they come
    from outside: HUP (a closed terminal), INT, QUIT, TERM, USR1, USR2, ALRM, VTALRM, PROF, XCPU,
    IO, PWR, STKFLT and the real-time signals (signal(7)).

    Left out: KILL and STOP, which nothing catches; SEGV, BUS, FPE, ILL, ABRT, SYS and TRAP, the
    process's own faults, after which no Python code can run safely; PIPE and XFSZ, which Python
    ignores so that a write fails with EPIPE or EFBIG (handled as errors) instead."""
    names = (
        "SIGHUP",
        "SIGINT",
        "SIGQUIT",
        "SIGTERM",
        "SIGUSR1",
        "SIGUSR2",
        "SIGALRM",
        "SIGVTALRM",
        "SIGPROF",
        "SIGXCPU",
        "SIGIO",
        "SIGPWR",
        "SIGSTKFLT",
    )
    found = {getattr(signal, name) for name in names if hasattr(signal, name)}
    if hasattr(signal, "SIGRTMIN"):
        found |= set(range(signal.SIGRTMIN, signal.SIGRTMAX + 1))
    return frozenset(int(s) for s in found) & {int(s) for s in signal.valid_signals()}


ENDING_SIGNALS = _ending_signals()


EMPTY_PATH = "empty path ''"


def is_empty_path(path) -> bool:
    """An empty name ('' on a command line) names no file; Path('') would be '.', the current folder."""
    return os.fspath(path) == ""


def cannot_write(path, reason: str) -> CdmError:
    return CdmError(f"cannot write {path}: {reason}")


def _refuse_empty(path) -> None:
    if is_empty_path(path):
        raise cannot_write("''", "it is an empty path; give a file name")


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _stat(path, shown) -> os.stat_result | None:
    """os.stat following symlinks; None if nothing is there (or a symlink dangles)."""
    try:
        return os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:  # a name too long, a symlink loop, a folder we may not enter
        raise cannot_write(shown, _reason(exc)) from None


def default_mode() -> int:
    """0666 & ~umask: the mode a shell redirection gives a new file."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def _name_max(folder: str) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def same_file(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def input_identities(inputs: Iterable[Path | None]) -> list[tuple[str, os.stat_result]]:
    """(name, stat) of each input that exists; `-` is standard input."""
    found = []
    for path in inputs:
        if path is None:
            continue
        try:
            found.append(
                ("the input on standard input", os.fstat(0))
                if str(path) == "-"
                else (f"the input {path}", os.stat(path))
            )
        except OSError:
            continue  # a missing input is reported by the reader
    return found


def _refuse_inputs(path, status: os.stat_result | None, inputs) -> None:
    for shown, identity in input_identities(inputs):
        if status is not None and same_file(status, identity):
            raise cannot_write(path, f"it is {shown}; refusing to overwrite it")


def check_output(path: Path, inputs: Iterable[Path | None] = ()) -> None:
    """Refuse an output path before any work is done, with the reason.

    Checks that it is not a folder, not the same file as an input (also through
    a symlink or a hard link), that its folder exists and takes a new file (the
    temporary file goes there), that an existing file is writable, and that its
    name is not too long.
    """
    _refuse_empty(path)
    status = _stat(path, path)
    _refuse_inputs(path, status, inputs)
    if status is not None and stat.S_ISDIR(status.st_mode):
        raise cannot_write(path, "is a directory")
    if status is not None and not stat.S_ISREG(status.st_mode):
        if not os.access(path, os.W_OK):
            raise cannot_write(path, os.strerror(errno.EACCES))
        return  # a device or FIFO is written in place
    target = os.path.realpath(path)
    folder, name = os.path.split(target)
    if not os.path.isdir(folder):
        raise cannot_write(path, f"the folder {folder} does not exist")
    if len(os.fsencode(name)) > _name_max(folder):
        raise cannot_write(path, os.strerror(errno.ENAMETOOLONG))
    if not os.access(folder, os.W_OK | os.X_OK):
        # access(2) also answers EROFS for a read-only file system.
        raise cannot_write(path, f"the folder {folder} is not writable")
    if status is not None and not os.access(target, os.W_OK):
        raise cannot_write(path, f"{os.strerror(errno.EACCES)} (the file is read-only)")
    # access(2) grants root every permission, yet a file system may refuse new files all the
    # same (/proc, /sys): create the temporary file write_file would, and remove it.
    pending: list[str] = []
    try:
        os.close(_create_temporary(path, folder, name, pending))
    finally:
        _remove(pending)


def check_outputs(outputs: Iterable[Path | None], inputs: Iterable[Path | None] = ()) -> None:
    """check_output for each given output, and refuse two outputs that are one file."""
    given = [p for p in outputs if p is not None]
    inputs = list(inputs)
    seen: dict[str, Path] = {}
    for path in given:
        check_output(path, inputs)
        status = _stat(path, path)
        key = f"{status.st_dev}:{status.st_ino}" if status is not None else os.path.realpath(path)
        if key in seen:
            raise cannot_write(path, f"it is also the output {seen[key]}; give two different files")
        seen[key] = path


def _write_all(fd: int, data: bytes | Iterable[bytes]) -> None:
    """os.write until everything is written (writes may be partial), a chunk at a time;
    data may also be an iterable of blocks, written as they come (a streamed report)."""
    for block in (data,) if isinstance(data, (bytes, bytearray, memoryview)) else data:
        view = memoryview(block)
        while view:
            written = os.write(fd, view[:CHUNK])
            view = view[written:]


def _write_in_place(path, target: str, data: bytes | Iterable[bytes]) -> None:
    """Write into an existing device or FIFO, as `> target` would, except that a FIFO no process
    reads is refused (ENXIO) where open(2) would wait for a reader for ever."""
    try:
        fd = os.open(target, os.O_WRONLY | os.O_TRUNC | os.O_CLOEXEC | os.O_NONBLOCK)
    except OSError as exc:
        if exc.errno == errno.ENXIO and _is_fifo(target):
            raise cannot_write(path, "no process is reading this FIFO; start its reader first") from None
        raise cannot_write(path, _reason(exc)) from None
    try:
        os.set_blocking(fd, True)  # once open, writes wait for the reader as they would after `>`
        _write_all(fd, data)
    except OSError as exc:
        raise cannot_write(path, _reason(exc)) from None
    finally:
        os.close(fd)


def _is_fifo(path: str) -> bool:
    try:
        return stat.S_ISFIFO(os.stat(path).st_mode)
    except OSError:
        return False


def _is_link(path) -> bool:
    try:
        return stat.S_ISLNK(os.lstat(path).st_mode)
    except OSError:
        return False


def _keep_owner(fd: int, status: os.stat_result) -> None:
    """Give the new file the old one's owner and group, as far as we may: root may do both, others the group."""
    if (status.st_uid, status.st_gid) == (os.geteuid(), os.getegid()):
        return
    for owner in (status.st_uid, -1):
        try:
            os.fchown(fd, owner, status.st_gid)
            return
        except OSError:
            continue


def _create_temporary(path, folder: str, name: str, pending: list[str]) -> int:
    """Create `.NAME.RANDOM.tmp` in `folder` exclusively; its name is in `pending` before it exists.

    A failure is "cannot write PATH: reason" (exit 2). In a folder that exists, ENOENT means
    that its file system takes no new names (procfs answers so): said as such, since "No such
    file or directory" would be read as PATH missing.
    """
    stem = os.fsdecode(os.fsencode(name)[:100])  # leave room in NAME_MAX for the decoration
    while True:
        candidate = os.path.join(folder, f".{stem}.{secrets.token_hex(4)}.tmp")
        pending.append(candidate)
        try:
            return os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o600)
        except FileExistsError:
            pending.pop()  # someone else's file: never remove it
        except OSError as exc:
            pending.pop()  # nothing was created
            if exc.errno == errno.ENOENT and os.path.isdir(folder):
                raise cannot_write(
                    path,
                    f"the folder {folder} takes no new files ({_reason(exc)}); the output "
                    "is written to a new file beside it, then renamed into place",
                ) from None
            raise cannot_write(path, _reason(exc)) from None


def _remove(pending: list[str]) -> None:
    """Remove the temporary files in `pending`, also on a signal of ENDING_SIGNALS, which arrives as
    an exception (see cli.common.guarded); a second signal waits until they are gone."""
    if not pending:
        return
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, ENDING_SIGNALS)
    try:
        for leftover in pending:
            try:
                os.unlink(leftover)
            except OSError:
                pass
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


def write_file(path, data: bytes | Iterable[bytes], *, replace_link: bool = False) -> None:
    """Write `data` (bytes, or an iterable of byte blocks) to `path` whole or not at all
    (see the module docstring).

    With `replace_link`, a symbolic link at `path` is replaced by the new file, its target left
    as it is: for the names cdm chooses inside an output folder (`cdm reproduce -o DIR`), where a
    link planted in DIR must not carry the output out of it. A path the user names is followed,
    as a shell's `>` follows it."""
    _refuse_empty(path)
    if replace_link and _is_link(path):
        status = None
        folder = os.path.realpath(os.path.dirname(os.path.abspath(path)))
        target = os.path.join(folder, os.path.basename(path))
    else:
        status = _stat(path, path)
        target = os.path.realpath(path)
    if status is not None and stat.S_ISDIR(status.st_mode):
        raise cannot_write(path, "is a directory")
    if status is not None and not stat.S_ISREG(status.st_mode):
        _write_in_place(path, os.fspath(path), data)  # by its own name: /dev/stdout may resolve to no path
        return
    folder, name = os.path.split(target)
    if not os.path.isdir(folder):
        raise cannot_write(path, f"the folder {folder} does not exist")
    pending: list[str] = []
    try:
        fd = _create_temporary(path, folder, name, pending)
        try:
            if status is not None:
                _keep_owner(fd, status)
                os.fchmod(fd, stat.S_IMODE(status.st_mode) & 0o777)  # never carry set-user-ID over to a report
            else:
                os.fchmod(fd, default_mode())
            _write_all(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(pending[-1], target)
        pending.clear()
    except OSError as exc:
        raise cannot_write(path, _reason(exc)) from None
    finally:
        _remove(pending)


MAX_INPUT_BYTES = 1 << 20  # 1 MiB: far beyond any spec or measured sweep


def input_name(path) -> str:
    """How messages name an input: its path, or <stdin> for `-`."""
    return "<stdin>" if str(path) == "-" else str(path)


def read_input(path, what: str, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of an input: a regular file of at most `limit` bytes, or standard input for `-`.

    FIFOs, devices and sockets are refused before they are opened (reading /dev/zero
    or a FIFO nobody writes would never end). `what` names the input in messages
    ("spec", "CSV table"). Every refusal is a SpecError (exit 2).
    """
    from ..errors import SpecError

    source = input_name(path)
    cap = f"{limit} bytes ({limit / (1 << 20):g} MiB)"

    def capped(stream) -> bytes:
        raw = stream.read(limit + 1)
        if len(raw) > limit:  # stdin, or a file that grew while read
            raise SpecError(f"{source}: larger than {cap}, the most a {what} may be")
        return raw

    if is_empty_path(path):
        raise SpecError(f"{EMPTY_PATH}: give a {what} file, or - for standard input")
    if str(path) == "-":
        stream = getattr(sys.stdin, "buffer", None)  # None: the interpreter found descriptor 0 closed
        try:
            if stream is None:
                raise OSError(errno.EBADF, "it is closed")
            return capped(stream)
        except OSError as exc:
            raise SpecError(f"cannot read standard input: {_reason(exc)}") from None
    try:
        try:
            status = os.stat(path)
        except FileNotFoundError:
            raise SpecError(f"{source}: no such file") from None
        if stat.S_ISDIR(status.st_mode):
            raise SpecError(f"{source}: is a directory, not a {what} file")
        if not stat.S_ISREG(status.st_mode):
            raise SpecError(
                f"{source}: is not a regular file (a FIFO, device or socket); "
                f"give a {what} file, or - for standard input"
            )
        if status.st_size > limit:
            raise SpecError(f"{source}: is {status.st_size} bytes; a {what} may be at most {cap}")
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
        with os.fdopen(fd, "rb") as stream:
            if not stat.S_ISREG(os.fstat(stream.fileno()).st_mode):  # swapped since the stat
                raise SpecError(f"{source}: is not a regular file")
            return capped(stream)
    except OSError as exc:
        raise SpecError(f"{source}: cannot be read ({_reason(exc)})") from None


def prepare_folder(folder: Path, files: list[str]) -> None:
    """Refuse an unusable output folder before any work: create it if only it is missing."""
    if folder.exists() and not folder.is_dir():
        raise CdmError(f"{folder}: exists and is not a folder")
    if not folder.exists():
        if not folder.resolve().parent.is_dir():
            raise CdmError(f"{folder}: its parent folder {folder.resolve().parent} does not exist")
        try:
            folder.mkdir()
        except OSError as exc:
            raise CdmError(f"cannot create {folder}: {exc.strerror}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CdmError(f"cannot write into {folder}: permission denied")
    for name in files:  # a link is replaced, not followed out of the folder (files.write_file)
        if (folder / name).is_dir() and not (folder / name).is_symlink():
            raise CdmError(f"{folder / name}: is a folder")
