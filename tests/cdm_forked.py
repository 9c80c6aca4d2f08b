"""`cdm ARGS` for the shell commands of the tests: the run is forked by tests/cdm_zygote.py.

Started as `python -I -S tests/cdm_forked.py ARGS` (a bare interpreter: a few milliseconds) with
CDM_FORK_SERVER naming the server's socket. It hands the server its arguments, working directory,
environment, umask and its own stdin, stdout and stderr; passes on the signals it is sent; and ends
as the child ended, with its exit code or by its signal. Where a forked child could not be what
`python -m cdm_cli` would be (a standard descriptor closed, which only a fresh interpreter sees as
sys.stdin None; a signal ignored, as a shell's background job has SIGINT and SIGQUIT; no server),
it becomes `python -m cdm_cli ARGS` itself.
"""

import json
import os
import signal
import socket
import sys

PASSED_ON = (signal.SIGHUP, signal.SIGINT, signal.SIGQUIT, signal.SIGTERM)


def _descriptors_open() -> bool:
    try:
        for fd in (0, 1, 2):
            os.fstat(fd)
    except OSError:
        return False
    return True


def _exec() -> None:
    os.execv(sys.executable, [sys.executable, "-m", "cdm_cli", *sys.argv[1:]])


address = os.environ.get("CDM_FORK_SERVER")
if not address or not _descriptors_open() or any(signal.getsignal(s) == signal.SIG_IGN for s in PASSED_ON):
    _exec()
umask = os.umask(0)
os.umask(umask)
request = {"args": sys.argv[1:], "cwd": os.getcwd(), "env": dict(os.environ), "umask": umask, "rlimits": {}}
server = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
try:
    server.connect(address)
except OSError:
    _exec()
socket.send_fds(server, [json.dumps(request).encode()], [0, 1, 2])
pid = json.loads(server.recv(4096))["pid"]
for number in PASSED_ON:
    signal.signal(number, lambda number, _: os.kill(pid, number))
code = os.waitstatus_to_exitcode(json.loads(server.recv(4096))["status"])
if code < 0:  # ended by a signal: so does this process
    signal.signal(-code, signal.SIG_DFL)
    os.kill(os.getpid(), -code)
sys.exit(code)
