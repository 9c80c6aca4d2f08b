"""Outputs that lose nothing: never onto an input, devices in place, modes kept, signals and full disks.

Signals, devices and disk-full cases run `cdm` in a child process with real signals
(os.kill) and real special files (/dev/full, /dev/null, os.mkfifo); those that are not
about the interpreter's start-up, exec or signals fork it from a pre-imported copy. Permission cases
as root drop CAP_DAC_OVERRIDE from the child, so that file modes bind it as they bind
a user.
"""

from __future__ import annotations

import ctypes
import errno
import json
import os
import resource
import select
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.errors import CdmError
from cdm_cli.io import files

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "specs" / "paper-q06.yaml"
LOOP = ROOT / "specs" / "pid-paper001-loop.yaml"
SOLVE = ROOT / "specs" / "sixth-order-solve.yaml"
runner = CliRunner()
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1"}


def cdm(*args: str, **options) -> subprocess.CompletedProcess:
    if "stdout" not in options and "stderr" not in options:
        options["capture_output"] = True
    return subprocess.run(
        [sys.executable, "-m", "cdm_cli", *args],
        cwd=ROOT,
        text=True,
        env=ENV,
        timeout=options.pop("timeout", 60),
        **options,
    )


@pytest.fixture
def forked(cdm_child):
    """`cdm ARGS` in a child process forked from a pre-imported cdm (conftest.CdmChild): its own
    descriptors (stdin, stdout, stderr as given, pipes by default) and umask, without the start-up.
    Tests about exec, capabilities, signals or SIGPIPE at start-up use cdm() instead."""

    def run(*args: str, **options) -> subprocess.CompletedProcess:
        return cdm_child.run(args, timeout=60, **options)

    return run


def temporaries(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.startswith(".") and p.name.endswith(".tmp")]


@pytest.fixture
def spec(tmp_path) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_bytes(SPEC.read_bytes())
    return path


# -- never onto an input -------------------------------------------------------------------
def _refused_onto(args: list[str], spec: Path, original: bytes, shown: str) -> None:
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert f"it is the input {shown}; refusing to overwrite it" in result.stderr
    assert spec.read_bytes() == original and stat.S_ISREG(spec.lstat().st_mode)


@pytest.mark.parametrize("command", ["design", "solve", "loop"])
def test_output_onto_the_spec_is_refused(tmp_path, command):
    source = {"design": SPEC, "solve": SOLVE, "loop": LOOP}[command]
    spec = tmp_path / "spec.yaml"
    spec.write_bytes(source.read_bytes())
    original = spec.read_bytes()
    _refused_onto([command, str(spec), "-o", str(spec)], spec, original, str(spec))


def test_output_onto_the_spec_through_a_symlink_or_a_hard_link_is_refused(tmp_path, spec):
    original = spec.read_bytes()
    (tmp_path / "link.yaml").symlink_to(spec.name)
    os.link(spec, tmp_path / "hard.yaml")
    _refused_onto(["design", str(spec), "-o", str(tmp_path / "link.yaml")], spec, original, str(spec))
    _refused_onto(["design", str(spec), "-o", str(tmp_path / "hard.yaml")], spec, original, str(spec))
    _refused_onto(["design", str(tmp_path / "link.yaml"), "-o", str(spec)], spec, original, str(tmp_path / "link.yaml"))
    _refused_onto(["loop", str(tmp_path / "link.yaml"), "-o", str(spec)], spec, original, str(tmp_path / "link.yaml"))


def test_picture_onto_the_spec_is_refused(tmp_path):
    spec = tmp_path / "spec.png"  # a spec may have any name
    spec.write_bytes(SPEC.read_bytes())
    original = spec.read_bytes()
    _refused_onto(["design", str(spec), "--plot", str(spec)], spec, original, str(spec))
    _refused_onto(["diagram", "--spec", str(spec), "--plot", str(spec)], spec, original, str(spec))


def test_output_onto_a_spec_read_from_standard_input_is_refused(spec, forked):
    original = spec.read_bytes()
    with open(spec, "rb") as stdin:
        result = forked("design", "-", "-o", str(spec), stdin=stdin)
    assert result.returncode == 2
    assert "it is the input on standard input; refusing to overwrite it" in result.stderr
    assert spec.read_bytes() == original


def test_report_and_picture_onto_one_file_are_refused(tmp_path, spec):
    picture = tmp_path / "both.png"
    result = runner.invoke(app, ["design", str(spec), "-o", str(picture), "--plot", str(picture)])
    assert result.exit_code == 2 and "it is also the output" in result.stderr
    assert not picture.exists()
    picture.write_bytes(b"old")  # also when the file exists, and through a symlink
    (tmp_path / "alias.png").symlink_to(picture.name)
    result = runner.invoke(app, ["design", str(spec), "-o", str(picture), "--plot", str(tmp_path / "alias.png")])
    assert result.exit_code == 2 and "it is also the output" in result.stderr
    assert picture.read_bytes() == b"old"


def test_every_output_is_checked_before_anything_is_written(tmp_path, spec):
    report = tmp_path / "report.json"
    result = runner.invoke(app, ["design", str(spec), "-o", str(report), "--plot", str(tmp_path / "no" / "p.png")])
    assert result.exit_code == 2 and f"the folder {tmp_path / 'no'} does not exist" in result.stderr
    assert not report.exists()
    result = runner.invoke(app, ["design", str(spec), "-o", str(tmp_path), "--plot", str(tmp_path / "p.png")])
    assert result.exit_code == 2 and "is a directory" in result.stderr
    assert not (tmp_path / "p.png").exists()


def test_a_name_too_long_is_refused_before_computing(tmp_path, spec):
    result = runner.invoke(app, ["design", str(spec), "-o", str(tmp_path / ("a" * 300))])
    assert result.exit_code == 2 and result.stderr.endswith(": File name too long\n")


def test_a_name_near_the_limit_is_written(tmp_path, spec):
    """The temporary name is shortened, so that a 250-byte name still works."""
    output = tmp_path / ("a" * 250)
    result = runner.invoke(app, ["design", str(spec), "-f", "json", "-o", str(output)])
    assert result.exit_code == 0, result.output
    assert json.loads(output.read_text())["name"] == "paper-q0.6"
    assert temporaries(tmp_path) == []


# -- permissions (a child without CAP_DAC_OVERRIDE when we are root) ----------------------------
def _bound_by_modes() -> None:
    if os.geteuid() == 0:
        libc = ctypes.CDLL(None, use_errno=True)
        for capability in (1, 2, 3):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH, CAP_FOWNER
            if libc.prctl(24, capability, 0, 0, 0) != 0:  # PR_CAPBSET_DROP: gone after exec
                os._exit(97)


def _without_override(*args: str) -> subprocess.CompletedProcess:
    result = cdm(*args, preexec_fn=_bound_by_modes)
    if result.returncode == 97:
        pytest.skip("cannot drop CAP_DAC_OVERRIDE here")
    return result


def test_a_read_only_folder_is_refused_before_computing(tmp_path, spec):
    folder = tmp_path / "read-only"
    folder.mkdir()
    report = tmp_path / "report.json"
    folder.chmod(0o555)
    try:
        result = _without_override("design", str(spec), "-o", str(report), "--plot", str(folder / "p.png"))
    finally:
        folder.chmod(0o755)
    assert result.returncode == 2, result.stderr
    assert result.stderr == f"cdm: error: cannot write {folder / 'p.png'}: the folder {folder} is not writable\n"
    assert not report.exists() and list(folder.iterdir()) == []


def test_a_read_only_file_is_not_replaced(tmp_path, spec):
    report = tmp_path / "report.json"
    report.write_text("keep me")
    report.chmod(0o444)
    result = _without_override("design", str(spec), "-o", str(report))
    assert result.returncode == 2
    assert result.stderr == f"cdm: error: cannot write {report}: Permission denied (the file is read-only)\n"
    assert report.read_text() == "keep me"


# -- modes ------------------------------------------------------------------------------------
@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077])
def test_a_new_file_gets_0666_minus_the_umask(tmp_path, spec, mask, forked):
    report, picture = tmp_path / "report.txt", tmp_path / "picture.png"
    result = forked("design", str(spec), "-o", str(report), "--plot", str(picture), umask=mask)
    assert result.returncode == 0, result.stderr
    assert stat.S_IMODE(report.stat().st_mode) == 0o666 & ~mask
    assert stat.S_IMODE(picture.stat().st_mode) == 0o666 & ~mask


def test_an_existing_file_keeps_its_mode(tmp_path, spec):
    report = tmp_path / "report.json"
    report.write_text("old")
    report.chmod(0o640)
    other = tmp_path / "other-name.json"
    os.link(report, other)
    result = runner.invoke(app, ["design", str(spec), "-f", "json", "-o", str(report)])
    assert result.exit_code == 0
    assert json.loads(report.read_text())["name"] == "paper-q0.6"
    assert stat.S_IMODE(report.stat().st_mode) == 0o640
    # Replaced by rename, so the file is whole or absent at every instant; the other hard link keeps the old text.
    assert other.read_text() == "old"


@pytest.mark.skipif(os.geteuid() != 0, reason="only root may give a file to another owner")
def test_an_existing_file_keeps_its_owner_and_group(tmp_path, spec):
    report = tmp_path / "report.json"
    report.write_text("old")
    os.chown(report, 1234, 5678)
    report.chmod(0o4755)  # set-user-ID is not carried over to a report
    result = runner.invoke(app, ["design", str(spec), "-f", "json", "-o", str(report)])
    assert result.exit_code == 0
    status = report.stat()
    assert (status.st_uid, status.st_gid) == (1234, 5678)
    assert stat.S_IMODE(status.st_mode) == 0o755


def test_a_symlinked_output_replaces_its_target_and_keeps_the_link(tmp_path, spec):
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target.name)
    result = runner.invoke(app, ["design", str(spec), "-f", "json", "-o", str(link)])
    assert result.exit_code == 0
    assert link.is_symlink() and json.loads(target.read_text())["name"] == "paper-q0.6"


# -- devices and FIFOs are written in place ------------------------------------------------------
def test_dev_null_stays_a_device():
    before = os.stat("/dev/null")
    result = runner.invoke(app, ["design", str(SPEC), "-o", "/dev/null"])
    assert result.exit_code == 0 and result.stdout == ""
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev


def test_a_fifo_is_written_into_and_stays_a_fifo(tmp_path, forked):
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    received = []
    reader_end = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # the reader is there before cdm opens the FIFO

    def read() -> None:
        select.select([reader_end], [], [], 30)  # a writer came: its data or its close
        os.set_blocking(reader_end, True)
        with os.fdopen(reader_end, "rb") as stream:
            received.append(stream.read())

    reader = threading.Thread(target=read)
    reader.start()
    result = forked("design", str(SPEC), "-f", "json", "-o", str(fifo))
    reader.join(30)
    assert result.returncode == 0, result.stderr
    assert json.loads(received[0])["name"] == "paper-q0.6"
    assert stat.S_ISFIFO(fifo.lstat().st_mode) and temporaries(tmp_path) == []


def test_a_fifo_nobody_reads_is_refused_not_waited_on(tmp_path, forked):
    """Before, open(2) of a FIFO without a reader blocked for ever; now cdm opens it without
    blocking, and the kernel's ENXIO (no reader) is exit 2."""
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    result = forked("design", str(SPEC), "-f", "json", "-o", str(fifo))
    assert result.returncode == 2
    assert (
        result.stderr == f"cdm: error: cannot write {fifo}: no process is reading this FIFO; start its reader first\n"
    )
    assert stat.S_ISFIFO(fifo.lstat().st_mode) and temporaries(tmp_path) == []


def test_a_fifo_in_the_reproduction_folder_is_refused_without_a_reader(tmp_path, forked):
    folder = tmp_path / "out"
    folder.mkdir()
    os.mkfifo(folder / "numbers.json")
    result = forked("reproduce", "paper001", "-o", str(folder))
    assert result.returncode == 2
    assert result.stderr.endswith(
        f"cdm: error: cannot write {folder / 'numbers.json'}: no process is reading this FIFO; start its reader first\n"
    )
    assert stat.S_ISFIFO((folder / "numbers.json").lstat().st_mode) and temporaries(folder) == []


def test_links_in_the_reproduction_folder_are_replaced_not_followed(tmp_path):
    """A link planted in DIR (to ../precious.txt) would have carried numbers.json, or a figure, out of
    the folder onto its target; the folder's files are cdm's own names, so the link itself is replaced."""
    folder = tmp_path / "out"
    folder.mkdir()
    precious, picture = tmp_path / "precious.txt", tmp_path / "precious.png"
    precious.write_text("keep me")
    picture.write_text("keep me too")
    (folder / "numbers.json").symlink_to("../precious.txt")
    (folder / "fig02.png").symlink_to(picture)
    (folder / "fig04.png").symlink_to(tmp_path)  # a link to a folder is a link as well
    result = runner.invoke(app, ["reproduce", "paper001", "-o", str(folder)])
    assert result.exit_code == 0, result.output
    assert precious.read_text() == "keep me" and picture.read_text() == "keep me too"
    for name in ("numbers.json", "fig02.png", "fig04.png"):
        assert not (folder / name).is_symlink() and (folder / name).is_file()
    assert json.loads((folder / "numbers.json").read_text())["paper"] == "paper001"
    assert (folder / "fig02.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and temporaries(folder) == []


def test_dev_stdout_on_a_pipe_is_written_in_place(forked):
    """/dev/stdout on a pipe resolves to no path (pipe:[...]); it is opened by its own name."""
    result = forked("design", str(SPEC), "-f", "json", "-o", "/dev/stdout")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["name"] == "paper-q0.6"


def test_schema_output_is_checked_like_any_other(tmp_path):
    result = runner.invoke(app, ["schema", "-o", str(tmp_path)])
    assert result.exit_code == 2 and "is a directory" in result.stderr
    result = runner.invoke(app, ["schema", "-o", "/dev/null"])
    assert result.exit_code == 0 and stat.S_ISCHR(os.stat("/dev/null").st_mode)


# -- write errors are exit 2 -------------------------------------------------------------------
def test_output_onto_dev_full(forked):
    result = forked("design", str(SPEC), "-o", "/dev/full")
    assert result.returncode == 2
    assert result.stderr == "cdm: error: cannot write /dev/full: No space left on device\n"


def test_picture_onto_dev_full_through_a_symlink(tmp_path, forked):
    (tmp_path / "full.png").symlink_to("/dev/full")
    result = forked("design", str(SPEC), "--plot", str(tmp_path / "full.png"), "-o", "/dev/null")
    assert result.returncode == 2
    assert result.stderr == f"cdm: error: cannot write {tmp_path / 'full.png'}: No space left on device\n"
    assert stat.S_ISCHR(os.stat(tmp_path / "full.png").st_mode)


@pytest.mark.parametrize("format", ["json", "table", "csv"])
def test_standard_output_on_dev_full(format, forked):
    with open("/dev/full", "w") as full:
        result = forked("design", str(SPEC), "-f", format, stdout=full)  # stderr: a pipe
    assert result.returncode == 2
    assert result.stderr == "cdm: error: cannot write standard output: No space left on device\n"


@pytest.mark.parametrize("format", ["json", "table"])
def test_a_reader_that_has_left_ends_the_run_quietly(format):
    """`cdm ... | head -1` when head is gone: exit 141, as when killed by SIGPIPE, and no message."""
    child = subprocess.Popen(
        [sys.executable, "-m", "cdm_cli", "design", str(SPEC), "-f", format],
        cwd=ROOT,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    child.stdout.close()  # before cdm writes: its first write(2) fails with EPIPE
    assert child.wait(60) == 141
    assert child.stderr.read() == b""


def _file_size_limited() -> None:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))


def test_a_file_that_cannot_grow_leaves_the_old_file_and_no_temporary(tmp_path, spec):
    """RLIMIT_FSIZE makes the write of the temporary file fail with EFBIG, as a full disk fails with ENOSPC."""
    report = tmp_path / "report.json"
    report.write_text("old report")
    result = cdm("design", str(spec), "-f", "json", "-o", str(report), preexec_fn=_file_size_limited)
    assert result.returncode == 2
    assert result.stderr == f"cdm: error: cannot write {report}: File too large\n"
    assert report.read_text() == "old report" and temporaries(tmp_path) == []


def test_a_read_only_file_system_is_exit_2_and_leaves_the_file(tmp_path, monkeypatch, spec):
    """No read-only mount is available to the tests: os.open answers EROFS as the kernel would."""
    report = tmp_path / "report.json"
    report.write_text("old report")

    real_open = os.open

    def read_only(path, flags, *args, **kwargs):
        if flags & os.O_CREAT:
            raise OSError(errno.EROFS, os.strerror(errno.EROFS))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", read_only)
    result = runner.invoke(app, ["design", str(spec), "-f", "json", "-o", str(report)])
    assert result.exit_code == 2
    assert result.stderr == f"cdm: error: cannot write {report}: Read-only file system\n"
    assert report.read_text() == "old report"


def test_write_file_raises_only_cdm_errors_and_cleans_up(tmp_path, monkeypatch):
    target = tmp_path / "out.txt"

    def failing(fd, data):
        os.write(fd, b"half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(files, "_write_all", failing)
    with pytest.raises(CdmError, match="cannot write .*out.txt: No space left on device"):
        files.write_file(target, b"whole text")
    assert not target.exists() and temporaries(tmp_path) == []


# -- signals --------------------------------------------------------------------------------------
SLOW_WRITER = """
import sys, time
from cdm_cli.io import files

def slow(fd, data):
    import os
    os.write(fd, data[: len(data) // 2])
    sys.stderr.write("half written\\n")
    sys.stderr.flush()
    time.sleep(60)
    os.write(fd, data[len(data) // 2:])

files._write_all = slow
sys.argv = ["cdm", *sys.argv[1:]]
from cdm_cli.cli import app
app()
"""


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_mid_write_removes_the_temporary_file(tmp_path, spec, signum, code):
    """A real signal while the temporary file is half written.

    The child is cdm with its low-level write slowed down (half the data, then a pause),
    so that the signal lands inside the write every time.
    """
    report = tmp_path / "report.json"
    report.write_text("old report")
    child = subprocess.Popen(
        [sys.executable, "-c", SLOW_WRITER, "design", str(spec), "-f", "json", "-o", str(report)],
        cwd=ROOT,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert child.stderr.readline() == "half written\n"
    [name] = temporaries(tmp_path)
    assert (tmp_path / name).stat().st_size > 0
    child.send_signal(signum)
    assert child.wait(30) == code
    assert "Traceback" not in child.stderr.read()
    assert temporaries(tmp_path) == [] and report.read_text() == "old report"


SLOW_BLOCKS = """
import os, sys, time
from cdm_cli.io import files

def slow(fd, data):
    for index, block in enumerate([data] if isinstance(data, bytes) else data):
        os.write(fd, block)
        if index == 0:
            sys.stderr.write("first block written\\n")
            sys.stderr.flush()
            time.sleep(60)

files._write_all = slow
sys.argv = ["cdm", *sys.argv[1:]]
from cdm_cli.cli import app
app()
"""


@pytest.mark.parametrize(
    "name", ["SIGHUP", "SIGQUIT", "SIGUSR1", "SIGUSR2", "SIGALRM", "SIGVTALRM", "SIGXCPU", "SIGRTMIN"]
)
def test_every_ending_signal_mid_sweep_removes_the_temporary_file(tmp_path, name):
    """Before, only TERM and INT were caught: HUP (a closed terminal), QUIT, USR1, ALRM and the rest
    ended the process by their default action and left .out.csv.XXXXXXXX.tmp behind. The child is
    cdm with its writes slowed (the sweep's first block, then a pause), so that the signal lands
    while the temporary file is open."""
    signum = getattr(signal, name)
    out = tmp_path / "out.csv"
    child = subprocess.Popen(
        [sys.executable, "-c", SLOW_BLOCKS, "sweep-q", "--points", "5000", "-f", "csv", "-o", str(out)],
        cwd=ROOT,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert child.stderr.readline() == "first block written\n"
    [name_of_temporary] = temporaries(tmp_path)
    assert (tmp_path / name_of_temporary).read_text().startswith("q,")
    child.send_signal(signum)
    assert child.wait(30) == 128 + signum
    assert child.stderr.read() == f"cdm: {signal.strsignal(signum)[0].lower()}{signal.strsignal(signum)[1:]}\n"
    assert temporaries(tmp_path) == [] and not out.exists()


def test_the_ending_signals_are_those_of_signal_7():
    """signal(7), Linux: the signals whose default action is Term or Core, less those no handler can
    catch (KILL) and those the process raises on itself by a fault (SEGV, BUS, FPE, ILL, ABRT, SYS,
    TRAP), and PIPE and XFSZ, which Python ignores so that writes fail with EPIPE and EFBIG."""
    term_or_core = {
        "SIGHUP",
        "SIGINT",
        "SIGQUIT",
        "SIGILL",
        "SIGTRAP",
        "SIGABRT",
        "SIGBUS",
        "SIGFPE",
        "SIGKILL",
        "SIGUSR1",
        "SIGSEGV",
        "SIGUSR2",
        "SIGPIPE",
        "SIGALRM",
        "SIGTERM",
        "SIGSTKFLT",
        "SIGXCPU",
        "SIGXFSZ",
        "SIGVTALRM",
        "SIGPROF",
        "SIGIO",
        "SIGPWR",
        "SIGSYS",
    }
    left_out = {
        "SIGKILL",
        "SIGSEGV",
        "SIGBUS",
        "SIGFPE",
        "SIGILL",
        "SIGABRT",
        "SIGSYS",
        "SIGTRAP",
        "SIGPIPE",
        "SIGXFSZ",
    }
    expected = {getattr(signal, n) for n in term_or_core - left_out}
    expected |= set(range(signal.SIGRTMIN, signal.SIGRTMAX + 1))  # real-time signals: Term
    assert files.ENDING_SIGNALS == expected


def test_a_hangup_the_caller_ignores_stays_ignored(tmp_path):
    """Under nohup (SIGHUP ignored) cdm does not start catching it: a HUP changes nothing, and the
    TERM after it ends the run as TERM does."""

    def nohup() -> None:
        signal.signal(signal.SIGHUP, signal.SIG_IGN)

    child = subprocess.Popen(
        [
            sys.executable,
            "-c",
            SLOW_BLOCKS,
            "sweep-q",
            "--points",
            "5000",
            "-f",
            "csv",
            "-o",
            str(tmp_path / "out.csv"),
        ],
        cwd=ROOT,
        env=ENV,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=nohup,
    )
    assert child.stderr.readline() == "first block written\n"
    child.send_signal(signal.SIGHUP)
    time.sleep(0.5)
    assert child.poll() is None
    child.send_signal(signal.SIGTERM)
    assert child.wait(30) == 143 and child.stderr.read() == "cdm: terminated\n"
    assert temporaries(tmp_path) == []


def test_sigterm_while_blocked_writing_into_a_fifo(tmp_path):
    """The test reads a FIFO slowly: cdm blocks in write(2), and SIGTERM still ends it at once."""
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    child = subprocess.Popen(
        [sys.executable, "-m", "cdm_cli", "sweep-q", "--points", "2000", "-f", "csv", "-o", str(fifo)],
        cwd=ROOT,
        env=ENV,
        stderr=subprocess.PIPE,
        text=True,
    )
    with open(fifo, "rb") as reader:
        assert reader.read(1000).startswith(b"q,")  # 1 kB of 600 kB: the rest waits in cdm
        wait_until(lambda: blocked_writing(child), "cdm blocked in write(2) on the FIFO", child)
        child.send_signal(signal.SIGTERM)
        assert child.wait(30) == 143
    assert child.stderr.read() == "cdm: terminated\n"
    assert stat.S_ISFIFO(fifo.lstat().st_mode) and temporaries(tmp_path) == []


def wait_until(condition, what: str, child: subprocess.Popen, timeout: float = 60.0) -> None:
    """Until condition() holds, polled: the state a signal is meant to find, whatever the load
    (a fixed pause lost the race on a busy machine). The child ending first fails the test."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert child.poll() is None, f"the child ended ({child.returncode}) before {what}"
        if condition():
            return
        time.sleep(0.02)
    raise AssertionError(f"not {what} after {timeout} s")


def _proc_status(pid: int, field: str) -> str:
    """A field of /proc/PID/status (proc(5))."""
    status = Path(f"/proc/{pid}/status").read_text()
    return next(line for line in status.splitlines() if line.startswith(f"{field}:")).split()[1]


def blocked_writing(child: subprocess.Popen) -> bool:
    """The child's main thread sleeps in the kernel's pipe write (/proc/PID/wchan, proc(5); a FIFO is a
    pipe): write(2) waits for a reader. A kernel that does not show wchan ("0") gets a pause instead."""
    wchan = Path(f"/proc/{child.pid}/wchan").read_text()
    if wchan == "0":
        time.sleep(0.2)
        return True
    return _proc_status(child.pid, "State") == "S" and wchan.endswith("pipe_write")


def handling(child: subprocess.Popen) -> bool:
    """cdm's command has every handler of the ending signals it catches in place (their bits in SigCgt,
    proc(5)): common.guarded sets them one by one just before the command's try block."""
    caught = int(_proc_status(child.pid, "SigCgt"), 16)
    return all(caught >> (signum - 1) & 1 for signum in files.ENDING_SIGNALS)


def test_sigterm_while_computing_writes_nothing(tmp_path):
    report = tmp_path / "report.json"
    # a table of a million-point sweep is written only at the end, and takes minutes to compute
    child = subprocess.Popen(
        [sys.executable, "-m", "cdm_cli", "sweep-q", "-n", "1000000", "-o", str(report)],
        cwd=ROOT,
        env=ENV,
        stderr=subprocess.PIPE,
        text=True,
    )
    # Sent once every handler is in place: one sent between two handlers' installation would end
    # the run otherwise (0.5 s after the TERM handler alone lost that race on a busy machine). Once
    # the sweep's worker threads run (1.7 s after the start at load 3), a TERM ends the run only after
    # every queued chunk: 42 s for 300,000 points; the test signals before that.
    wait_until(lambda: handling(child), "every ending signal handled", child)
    child.send_signal(signal.SIGTERM)
    assert child.wait(30) == 143
    assert child.stderr.read() == "cdm: terminated\n"
    assert not report.exists() and temporaries(tmp_path) == []
