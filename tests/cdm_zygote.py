"""A pre-imported `python -m cdm_cli`, forked once per run: the tests' child processes without the start-up.

Started once per test process (see `cdm_child` in conftest.py) with the environment the tests give
their children. It imports every module of the package, then waits on two Unix sockets: the test
process's own (argv[1], connected; its end of file stops the server) and a listening one (argv[2]),
to which tests/cdm_forked.py connects once per run, so that a shell command's `cdm` is forked too.
For each request (JSON: argv, cwd, env, umask, rlimits; and the three descriptors that become stdin,
stdout and stderr, passed with SCM_RIGHTS) it forks; the child applies the request and runs
`cdm_cli` as `-m` does (runpy, run_name="__main__"), at top level, so that its exit status, its
flushing of stdout at exit and its handling of an uncaught exception are the interpreter's own.
The server sends the child's pid, then its wait status.
"""

import gc
import json
import os
import resource
import runpy
import selectors
import socket
import sys

# As `python -m` does, the working directory (the project's root) comes first on the path, not tests/.
sys.path[0] = os.getcwd()
import pkgutil  # noqa: E402

import cdm_cli  # noqa: E402

# Every module of the package (all that a command may import on demand), once here rather than in
# each child: `python -m cdm_cli` spends most of a refusal's time importing. Not __main__, which runs.
for module in pkgutil.walk_packages(cdm_cli.__path__, "cdm_cli."):
    if module.name != "cdm_cli.__main__":
        __import__(module.name)

# What the imports made is left out of the collector's view: the children's exit does not walk it
# (0.06 s instead of 0.2 s each); every child still exits through the interpreter's own shutdown.
gc.freeze()


def serve(control: socket.socket, listener: socket.socket | None):
    """Fork a child per request; return (request, descriptors) in the child, exit at the control's end."""
    waiting = selectors.DefaultSelector()
    waiting.register(control, selectors.EVENT_READ)
    if listener is not None:
        waiting.register(listener, selectors.EVENT_READ)
    while True:
        for key, _ in waiting.select():
            connection = control if key.fileobj is control else listener.accept()[0]
            message, fds, _, _ = socket.recv_fds(connection, 1 << 20, 3)
            if not message:
                if connection is control:
                    sys.exit(0)
                connection.close()
                continue
            pid = os.fork()
            if pid == 0:
                waiting.close()
                for own in (control, listener, connection):
                    if own is not None:
                        own.close()
                return json.loads(message), fds
            for fd in fds:
                os.close(fd)
            connection.sendall(json.dumps({"pid": pid}).encode() + b"\n")
            _, status = os.waitpid(pid, 0)
            connection.sendall(json.dumps({"status": status}).encode() + b"\n")
            if connection is not control:
                connection.close()


request, fds = serve(
    socket.socket(fileno=int(sys.argv[1])), socket.socket(fileno=int(sys.argv[2])) if len(sys.argv) > 2 else None
)

# The child: only here, with its own descriptors, working directory, environment, umask and limits.
for target, fd in enumerate(fds):
    os.dup2(fd, target)
    os.close(fd)
if request.get("cwd"):
    os.chdir(request["cwd"])
    sys.path[0] = os.getcwd()
os.environ.clear()
os.environ.update(request["env"])
if request["umask"] is not None:
    os.umask(request["umask"])
for name, limits in request["rlimits"].items():
    resource.setrlimit(getattr(resource, name), tuple(limits))
sys.argv = ["-m", *request["args"]]  # runpy puts the path of cdm_cli/__main__.py first, as -m does
del request, fds, serve
runpy.run_module("cdm_cli", run_name="__main__", alter_sys=True)
