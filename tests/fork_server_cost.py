"""What the fork server saves: CPU (user + sys) of the same `cdm` runs, forked (conftest.CdmChild) and
from scratch (conftest.CdmExec, `python -m cdm_cli`), side by side in one run:

    python tests/fork_server_cost.py [RUNS]

A forked run's CPU is counted in the server's, which is waited for at its end: so the server's own
start-up (one `--version`) is measured apart and taken off.
"""

import resource
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import conftest  # noqa: E402

CASES = [["design", "tests/data/hostile/billion-laughs.yaml"], ["design", "specs/paper-q06.yaml", "-f", "json"]]


def _children_cpu() -> float:
    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    return used.ru_utime + used.ru_stime


def _cost(make, runs: int) -> float:
    """CPU of the runner's start-up and exit, its RUNS runs of each case and one `--version`."""
    start = _children_cpu()
    child = make()
    child.run(["--version"])
    for args in CASES:
        for _ in range(runs):
            result = child.run(args)
            assert result.returncode in (0, 2), result.stderr
    if hasattr(child, "close"):
        child.close()
    return _children_cpu() - start


if __name__ == "__main__":
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    server = _cost(lambda: conftest.CdmChild(conftest.CHILD_ENV), 0)
    forked = _cost(lambda: conftest.CdmChild(conftest.CHILD_ENV), runs) - server
    fresh = _cost(lambda: conftest.CdmExec(conftest.CHILD_ENV), runs)
    count = runs * len(CASES)
    print(f"fork server start-up and exit: {server:.2f} s CPU, once per test process")
    print(f"per run: forked {forked / count:.3f} s CPU, python -m cdm_cli {fresh / count:.3f} s CPU")
    print(f"ratio: {fresh / max(forked, 1e-9):.1f}x")
