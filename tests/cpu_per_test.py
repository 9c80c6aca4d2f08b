"""CPU time (user + sys) per test, children included, and its sum by directory and file.

A pytest plugin, loaded only on demand; each test process writes PREFIX.<worker>.json:

    CPU_PER_TEST=/tmp/cpu PYTHONPATH=tests python -m pytest -p no:cacheprovider -n 2 -p cpu_per_test
    python tests/cpu_per_test.py /tmp/cpu          # the sums, and the 40 dearest tests

A test's time is that of its process and of every descendant: those waited for (os.times) and
those still running, read from /proc/PID/stat (utime, stime, cutime, cstime; proc(5)), so that the
runs of the fork server (tests/cdm_zygote.py, which waits for each of its children) count for the
test that asked for them. Module and session fixtures count for the first test that uses them.
Reading /proc costs about 3 ms per test, some 12 s of a whole run (in the figures, not in the tests).
"""

import collections
import glob
import json
import os
import sys

import pytest

TICKS = os.sysconf("SC_CLK_TCK")
_TIMES: dict[str, float] = {}


def _cpu() -> float:
    """CPU seconds of this process, of its children waited for, and of every live descendant."""
    parents: dict[int, list[tuple[int, float]]] = collections.defaultdict(list)
    for name in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{name}/stat") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()
        except OSError:
            continue  # ended meanwhile: its parent has waited for it, or will
        parents[int(fields[1])].append((int(name), sum(int(f) for f in fields[11:15]) / TICKS))
    total, open_ = 0.0, [os.getpid()]
    while open_:
        for pid, seconds in parents.pop(open_.pop(), []):
            total += seconds
            open_.append(pid)
    own = os.times()
    return total + own.user + own.system + own.children_user + own.children_system


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Around setup, call and teardown, in the process that runs the test (an xdist worker)."""
    start = _cpu()
    yield
    _TIMES[item.nodeid] = _cpu() - start


def pytest_sessionfinish(session):
    prefix = os.environ.get("CPU_PER_TEST")
    if prefix:
        with open(f"{prefix}.{os.environ.get('PYTEST_XDIST_WORKER', 'main')}.json", "w") as out:
            json.dump(_TIMES, out)


def summary(prefix: str, dearest: int = 40) -> None:
    times: dict[str, float] = {}
    for path in glob.glob(f"{prefix}.*.json"):
        with open(path) as data:
            times.update(json.load(data))
    total = sum(times.values())
    print(f"{len(times)} tests, {total:.1f} s of CPU in the tests")
    for title, key_of in (("directory", lambda path: path.rsplit("/", 1)[0]), ("file", lambda path: path)):
        sums: collections.Counter = collections.Counter()
        for nodeid, seconds in times.items():
            sums[key_of(nodeid.split("::")[0])] += seconds
        print(f"\nby {title}")
        for key, seconds in sums.most_common():
            print(f"{seconds:8.1f} s {100 * seconds / total:5.1f} %  {key}")
    print("\ndearest tests")
    for nodeid, seconds in sorted(times.items(), key=lambda kv: -kv[1])[:dearest]:
        print(f"{seconds:8.2f} s  {nodeid}")


if __name__ == "__main__":
    summary(sys.argv[1])
