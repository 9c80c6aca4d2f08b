"""A pre-imported `python -m cdm_cli`, forked once per run: the tests' child processes without the start-up.

Started once per test process (see `cdm_child` in conftest.py) with the environment the tests give
their children. It imports every module of the package, then waits
on a Unix socket. For each request (JSON: argv, cwd, env, umask, rlimits; and the three descriptors
that become stdin, stdout and stderr, passed with SCM_RIGHTS) it forks; the child applies the request
and runs `cdm_cli` as `-m` does (runpy, run_name="__main__"), at top level, so that its exit status,
its flushing of stdout at exit and its handling of an uncaught exception are the interpreter's own.
The server sends the child's pid, then its wait status.
"""

import gc
import json
import os
import resource
import runpy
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

server = socket.socket(fileno=int(sys.argv[1]))
while True:
    message, fds, _, _ = socket.recv_fds(server, 1 << 20, 3)
    if not message:
        sys.exit(0)
    request = json.loads(message)
    pid = os.fork()
    if pid == 0:
        break
    for fd in fds:
        os.close(fd)
    server.sendall(json.dumps({"pid": pid}).encode() + b"\n")
    _, status = os.waitpid(pid, 0)
    server.sendall(json.dumps({"status": status}).encode() + b"\n")

# The child: only here, with its own descriptors, environment, umask and limits.
server.close()
for target, fd in enumerate(fds):
    os.dup2(fd, target)
    os.close(fd)
os.environ.clear()
os.environ.update(request["env"])
if request["umask"] is not None:
    os.umask(request["umask"])
for name, limits in request["rlimits"].items():
    resource.setrlimit(getattr(resource, name), tuple(limits))
sys.argv = ["-m", *request["args"]]  # runpy puts the path of cdm_cli/__main__.py first, as -m does
del json, message, request, fds, server
runpy.run_module("cdm_cli", run_name="__main__", alter_sys=True)
