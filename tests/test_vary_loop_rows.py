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
    return [1.0, 0, 2 * k, 0, 0], [[k]], [0.018751164134380768, 0.31381080472827333, 0.8377964039278685, 1.0], \
        [[0.3421199311399777, -0.33246881074734014, 0.5512499799182331, 0.09111569916003864]]


def _same(a, b):
    if a is None or b is None:
        return a is b
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


def pole_first(gain):
    """The cart-pole with phi as the first output: B_p1(0) = 0, so there is no prefilter and no
    reference response (the rows have margins only)."""
    ap, (bx, bphi), ac, (cx, cphi) = cart_pole(gain)
    return ap, [bphi, bx], ac, [cphi, cx]


@pytest.mark.parametrize("problem_at, nominal, outputs, changes", [
    (cart_pole, 39.0625, ("x", "phi"), np.linspace(-0.9, 3.0, 14)),
    (pole_first, 39.0625, ("phi", "x"), np.linspace(-0.5, 0.5, 3)),
    (acc, 1.0, ("y",), np.concatenate(([-1.0], np.linspace(-0.6, 2.0, 14)))),  # k = 0: P = Ac s^4, zeros
], ids=["cart-pole", "no-prefilter", "acc"])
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
