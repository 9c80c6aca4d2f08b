import os
import sys
import warnings
from pathlib import Path

import pytest  # noqa: E402

# Imported before numpy, the command line sets one BLAS thread per process (cdm_cli/cli/__init__.py):
# here per test worker, so that two workers on two cores do not run four BLAS threads.
import cdm_cli.cli  # noqa: E402, F401

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"


@pytest.fixture
def root() -> Path:
    return ROOT


def _precision() -> int:
    mpmath = sys.modules.get("mpmath")
    return mpmath.mp.dps if mpmath is not None else 15  # mpmath's default


@pytest.fixture(scope="session", autouse=True)
def _libraries_imported():
    """Some libraries add warning filters when first imported; import them once, before any test,
    so that the guard below sees only what a test itself changes."""
    import importlib

    for name in (
        "numpy",
        "scipy.signal",
        "scipy.optimize",
        "scipy.linalg",
        "matplotlib",
        "control",
        "mpmath",
        "jsonschema",
        "hypothesis",
        "pydantic",
        "yaml",
        "rich.console",
    ):
        try:
            importlib.import_module(name)
        except ImportError:
            pass
        if name == "matplotlib":
            sys.modules[name].use("Agg")  # as plots/figures.py does; no display is needed
            importlib.import_module("matplotlib.pyplot")


@pytest.fixture(autouse=True)
def no_leaked_state(_libraries_imported):
    """Warning filters and mpmath's precision are global: a test that changes them fails here."""
    filters, precision = list(warnings.filters), _precision()
    yield
    assert warnings.filters == filters, "the test left the warning filters changed"
    assert _precision() == precision, "the test left mpmath.mp.dps changed"


# -- child processes of `python -m cdm_cli`, forked from a pre-imported copy ------------------
class CdmChild:
    """Runs `python -m cdm_cli ARGS` as a real child process (its own descriptors, environment, umask
    and resource limits; exit status from wait) forked from tests/cdm_zygote.py, which has already
    imported the package: each run then costs milliseconds, not the 0.3-1 s of an interpreter's
    start-up. Tests about the start-up itself, exec, capabilities or signals use subprocess instead.
    The answer is a subprocess.CompletedProcess, decoded as subprocess does with text=True."""

    def __init__(self, env: dict[str, str]):
        import socket
        import subprocess
        import tempfile

        self.env = dict(env)
        self._socket, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        # Where tests/cdm_forked.py (the `cdm` of a shell command) reaches the same server.
        self._folder = tempfile.TemporaryDirectory(prefix="cdm-fork-server-")
        self.address = os.path.join(self._folder.name, "socket")
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        listener.bind(self.address)
        listener.listen()
        self._server = subprocess.Popen(
            [sys.executable, str(ROOT / "tests" / "cdm_zygote.py"), str(theirs.fileno()), str(listener.fileno())],
            cwd=ROOT,
            env=self.env,
            pass_fds=[theirs.fileno(), listener.fileno()],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
        )
        theirs.close()
        listener.close()

    def close(self) -> None:
        self._socket.close()  # the server reads end of file and exits
        self._server.wait(timeout=30)
        self._folder.cleanup()

    def run(
        self,
        args,
        *,
        stdin=None,
        stdout=None,
        stderr=None,
        timeout: float = 60.0,
        umask: int | None = None,
        rlimits: dict[str, tuple[int, int]] | None = None,
    ):
        """stdin, stdout, stderr: an open file, whose descriptor the child gets; by default stdin is
        /dev/null and stdout and stderr are pipes, read into the result (capture_output=True)."""
        import json
        import locale
        import selectors
        import signal
        import socket
        import subprocess
        import time

        args = [str(a) for a in args]
        owned, theirs, pipes = [], [], {}
        with open(os.devnull, "rb") as null:
            for stream, given in (("stdin", stdin), ("stdout", stdout), ("stderr", stderr)):
                if given is not None:
                    theirs.append(given.fileno())
                elif stream == "stdin":
                    theirs.append(os.dup(null.fileno()))
                    owned.append(theirs[-1])
                else:
                    read, write = os.pipe()
                    pipes[stream] = read
                    theirs.append(write)
                    owned.append(write)
            request = {"args": args, "env": self.env, "umask": umask, "rlimits": rlimits or {}}
            socket.send_fds(self._socket, [json.dumps(request).encode()], theirs)
        for fd in owned:
            os.close(fd)
        pid = json.loads(self._socket.recv(4096))["pid"]
        chunks = {name: [] for name in pipes}
        deadline = time.monotonic() + timeout
        with selectors.DefaultSelector() as selector:
            for name, fd in pipes.items():
                selector.register(fd, selectors.EVENT_READ, name)
            while selector.get_map():
                left = deadline - time.monotonic()
                if left <= 0:
                    os.kill(pid, signal.SIGKILL)
                    self._socket.recv(4096)
                    for fd in pipes.values():
                        os.close(fd)
                    raise subprocess.TimeoutExpired(["python", "-m", "cdm_cli", *args], timeout)
                for key, _ in selector.select(left):
                    data = os.read(key.fd, 1 << 16)
                    if data:
                        chunks[key.data].append(data)
                    else:
                        selector.unregister(key.fd)
                        os.close(key.fd)
        self._socket.settimeout(max(deadline - time.monotonic(), 0.001))
        try:
            status = json.loads(self._socket.recv(4096))["status"]
        except TimeoutError:
            os.kill(pid, signal.SIGKILL)
            self._socket.settimeout(None)
            self._socket.recv(4096)
            raise subprocess.TimeoutExpired(["python", "-m", "cdm_cli", *args], timeout) from None
        self._socket.settimeout(None)
        encoding = locale.getpreferredencoding(False)

        def text(name):  # as subprocess.run(..., text=True) decodes
            if name not in chunks:
                return None
            return b"".join(chunks[name]).decode(encoding).replace("\r\n", "\n").replace("\r", "\n")

        return subprocess.CompletedProcess(
            ["python", "-m", "cdm_cli", *args], os.waitstatus_to_exitcode(status), text("stdout"), text("stderr")
        )


# The environment every child of the tests gets: one BLAS thread, no bytecode written into the tree.
CHILD_ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1"}


class CdmExec:
    """The same runs as CdmChild, each by `python -m cdm_cli` from scratch (start-up included): what the
    fork server saves is measured against this (tests/README.md), with CDM_TESTS_EXEC=1 in the environment."""

    address = None  # no server: the shell commands of tests/docs/test_docs.py exec `python -m cdm_cli` too

    def __init__(self, env: dict[str, str]):
        self.env = dict(env)

    def run(self, args, *, stdin=None, stdout=None, stderr=None, timeout=60.0, umask=None, rlimits=None):
        import resource
        import subprocess

        def apply() -> None:  # in the child, before exec
            if umask is not None:
                os.umask(umask)
            for name, limits in (rlimits or {}).items():
                resource.setrlimit(getattr(resource, name), tuple(limits))

        return subprocess.run(
            [sys.executable, "-m", "cdm_cli", *map(str, args)],
            cwd=ROOT,
            env=self.env,
            stdin=stdin if stdin is not None else subprocess.DEVNULL,
            stdout=stdout if stdout is not None else subprocess.PIPE,
            stderr=stderr if stderr is not None else subprocess.PIPE,
            text=True,
            timeout=timeout,
            preexec_fn=apply,
        )


@pytest.fixture(scope="session")
def cdm_child():
    if os.environ.get("CDM_TESTS_EXEC"):
        yield CdmExec(CHILD_ENV)
        return
    child = CdmChild(CHILD_ENV)
    yield child
    child.close()
