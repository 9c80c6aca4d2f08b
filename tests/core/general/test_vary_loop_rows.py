"""`cdm vary` on a loop spec computes its rows in batches (core.general.parametric.vary_loop): the margins
of all values in one call, the step metrics in one call, no roots. Each row must be what the
one-loop analysis (core.general.multi_output.analyze_outputs, behind `cdm loop`) gives that value.

Plants: the cart-pole of specs/cart-pole-loop.yaml (two outputs, x and phi, the gain of the phi
numerator varied: unstable at small and large gains) and the ACC benchmark of
specs/acc-benchmark-loop.yaml (k varied, one output)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cdm_cli.core.general.multi_output import analyze_outputs
from cdm_cli.core.general.parametric import vary_loop

CART_POLE_BC = ([-4.031242126480226, -2.6874947509868172], [-0.7858664651045609, -6.501510976736376])


def cart_pole(gain):
    return [1, 0, -73.5, 0, 0], [[1, 0, -73.5], [-gain, 0, 0]], [1.0], list(CART_POLE_BC)


def acc(k):
    return (
        [1.0, 0, 2 * k, 0, 0],
        [[k]],
        [0.018751164134380768, 0.31381080472827333, 0.8377964039278685, 1.0],
        [[0.3421199311399777, -0.33246881074734014, 0.5512499799182331, 0.09111569916003864]],
    )


def _same(a, b):
    if a is None or b is None:
        return a is b
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


def pole_first(gain):
    """The cart-pole with phi as the first output: B_p1(0) = 0, so there is no prefilter and no
    reference response (the rows have margins only)."""
    ap, (bx, bphi), ac, (cx, cphi) = cart_pole(gain)
    return ap, [bphi, bx], ac, [cphi, cx]


@pytest.mark.parametrize(
    "problem_at, nominal, outputs, changes",
    [
        (cart_pole, 39.0625, ("x", "phi"), np.linspace(-0.9, 3.0, 14)),
        (pole_first, 39.0625, ("phi", "x"), np.linspace(-0.5, 0.5, 3)),
        (acc, 1.0, ("y",), np.concatenate(([-1.0], np.linspace(-0.6, 2.0, 14)))),  # k = 0: P = Ac s^4, zeros
    ],
    ids=["cart-pole", "no-prefilter", "acc"],
)
def test_every_row_is_the_one_loop_analysis_of_its_value(problem_at, nominal, outputs, changes):
    rows = vary_loop(problem_at, "p", nominal, changes, outputs)
    assert len(rows) == len(changes) and any(r.stable for r in rows)
    for row in rows:
        if row.margins is None:  # a zero coefficient of P: no analysis, as analyze_outputs refuses it
            assert not row.stable and row.value == 0.0 and 0.0 in row.closed_loop
            continue
        alone = analyze_outputs(*problem_at(row.value), outputs, disturbances=False)
        assert row.closed_loop == tuple(alone.polynomial.coefficients)
        assert row.stable == alone.polynomial.stable
        for key in ("phase_margin_deg", "gain_margin", "ms", "mt", "stable", "gain_crossings_rad_s"):
            assert _same(getattr(row.margins, key), getattr(alone.margins, key)), key
        if not row.stable or alone.prefilter is None:
            assert row.reference is None and row.control_effort is None
            continue
        for name in outputs:
            assert row.reference[name] == alone.reference[name]  # Excursion: peak, times, metrics, all equal
        assert row.control_effort == alone.control_effort


def test_batches_give_the_rows_of_one_batch(monkeypatch):
    """The values are analysed VARY_CHUNK at a time, with progress after each batch: the rows are those
    of one batch of all values, and progress reaches every batch end."""
    import cdm_cli.core.general.parametric as parametric

    changes = np.linspace(-0.6, 1.5, 37)
    calls = []
    batched = vary_loop(acc, "k", 1.0, changes, ["y"], progress=lambda done, total: calls.append((done, total)))
    monkeypatch.setattr(parametric, "VARY_CHUNK", 1000)
    whole = vary_loop(acc, "k", 1.0, changes, ["y"])
    assert repr(batched) == repr(whole)  # repr: every float to the last bit, NaN equal to NaN
    assert calls == [(16, 37), (32, 37), (37, 37)]


def test_work_bound_refuses_before_computing(monkeypatch):
    """points x order of P above 100,000 is refused (exit 2) with an estimate, before any value is analysed:
    an order-50 loop at 2,001 points (100,050) is refused, at 2,000 it would run."""
    from typer.testing import CliRunner

    import cdm_cli.core.general.parametric as parametric
    from cdm_cli.api.general import MAX_VARY_WORK, _check_vary_work
    from cdm_cli.cli import app

    def never(*args, **kwargs):
        raise AssertionError("computed before the bound was checked")

    monkeypatch.setattr(parametric, "vary_loop", never)
    spec = {
        "parameters": {"k": 1.0},
        "plant": {"num": ["k"], "den": np.poly(-np.linspace(1, 2, 50)).tolist()},
        "controller": {"Ac": [1.0], "Bc": [1.0]},
    }
    import json
    import tempfile

    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as handle:
        json.dump(spec, handle)
    result = CliRunner().invoke(app, ["vary", handle.name, "--param", "k", "-n", "2001"])
    assert result.exit_code == 2, result.output
    assert "--points 2001 on a loop of order 50: 2001 x 50 = 100,050 is above the bound of 100,000" in result.stderr
    assert "an estimated 7 min or more" in result.stderr and "use at most 2,000 points" in result.stderr
    _check_vary_work(2000, 50)  # at the bound: allowed
    assert MAX_VARY_WORK == 100_000


def test_progress_lines_on_a_stderr_that_is_not_a_terminal(monkeypatch, capsys):
    """With lines=True and a stderr that is no terminal: nothing for the first 3 s, then a line, then one every
    10 s, each with the count done and an estimate of the time left (elapsed times the share left)."""
    from cdm_cli.cli.common import Progress

    ticks = [0.0, 1.0, 3.5, 4.0, 13.0, 14.0]
    monkeypatch.setattr("time.monotonic", lambda: ticks.pop(0) if len(ticks) > 1 else ticks[0])
    progress = Progress(100, "varying", minimum=10, lines=True)
    for done in (10, 35, 40, 65, 70):
        progress(done, 100)
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "cdm: varying 35 of 100 (35 %), 4 s so far, about 6 s left",
        "cdm: varying 70 of 100 (70 %), 14 s so far, about 6 s left",
    ]
