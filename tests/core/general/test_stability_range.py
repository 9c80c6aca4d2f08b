"""The exact stability interval of one parameter, against closed forms and brute force."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from cdm_cli.core.general.diophantine import solve
from cdm_cli.core.general.stability_range import stability_range


def roots_stable(coefficients) -> bool:
    """Reference Hurwitz test by the roots, independent of the Routh array used in the module."""
    c = np.trim_zeros(np.asarray(coefficients, float), "f")
    return len(c) > 1 and bool(np.all(np.roots(c).real < 0))


def bisect_edge(p0, p1, inside, outside, steps=60):
    for _ in range(steps):
        middle = 0.5 * (inside + outside)
        if roots_stable(np.asarray(p0) + middle * np.asarray(p1)):
            inside = middle
        else:
            outside = middle
    return 0.5 * (inside + outside)


def test_third_order_routh_closed_form():
    """s^3 + 2 s^2 + s + k: Routh gives 0 < k < 2 (2 * 1 > k), the pair crossing at w = 1."""
    result = stability_range([1, 2, 1, 0], [0, 0, 0, 1])
    assert result.intervals == ((0.0, pytest.approx(2.0, rel=1e-14)),)
    crossing = [b for b in result.boundaries if b.kind == "s = +-jw"]
    assert crossing[0].omega == pytest.approx(1.0, rel=1e-12)


def test_unbounded_and_sign_reversed_intervals():
    """s^3 + (1 + k) s^2 + s + 1 is Hurwitz iff (1 + k) * 1 > 1, so k > 0; with -k, k < 0."""
    assert stability_range([1, 1, 1, 1], [0, 1, 0, 0]).intervals == ((0.0, np.inf),)
    assert stability_range([1, 1, 1, 1], [0, -1, 0, 0]).intervals == ((-np.inf, 0.0),)


def test_never_stable():
    """s^2 + k has roots +-j sqrt(k) or a positive real root for every k: no interval."""
    assert stability_range([1, 0, 0], [0, 0, 1]).intervals == ()


# cdmtb samples/example_acc.py (ACC benchmark, CDM book section 4.3): m1 = m2 = 1,
# Ap = m1 m2/k s^4 + (m1 + m2) s^2, Bp = 1, Ac and Bc of degree 3, and four CDM designs.
# The sample finds kmin and kmax by scanning k in steps of 0.01 from k = 1.
ACC_DESIGNS = [
    ([2.5, 2, 2, 2, 2, 2], 6.0),
    ([2.5, 2, 1.5, 1.5, 1.5, 2], 6.0),
    ([2, 2.5, 1.5, 1.5, 1.5, 4], 6.0),
    ([2.0, 2.5, 1.5, 1.5, 1.5, 6], 6.05),
]


@pytest.mark.parametrize("gamma, tau", ACC_DESIGNS)
def test_acc_benchmark_spring_constant_range(gamma, tau):
    """k Ap = m1 m2 s^4 + k (m1 + m2) s^2, so k P = Ac m1 m2 s^4 + k (Ac (m1 + m2) s^2 + Bc): affine in k."""
    solution = solve([1, 0, 2, 0, 0], [1], ["l3", "l2", "l1", "l0"], ["k3", "k2", "k1", "k0"], gamma, tau).solutions[0]
    ac = [solution.controller[n] for n in ("l3", "l2", "l1", "l0")]
    bc = [solution.controller[n] for n in ("k3", "k2", "k1", "k0")]
    p0 = np.polymul(ac, [1, 0, 0, 0, 0])
    p1 = np.polyadd(np.polymul(ac, [2, 0, 0]), bc)
    p1 = np.concatenate([np.zeros(len(p0) - len(p1)), p1])
    low, high = stability_range(p0, p1).containing(1.0)
    # the sample's own scan: the last stable k on the 0.01 grid on either side of k = 1
    grid_high = next(k for k in np.arange(1, 10, 0.01) if not roots_stable(p0 + (k + 0.01) * p1))
    grid_low = next(k for k in np.arange(1, 0, -0.01) if not roots_stable(p0 + (k - 0.01) * p1))
    assert grid_low - 0.01 < low < grid_low and grid_high < high < grid_high + 0.01
    assert low == pytest.approx(bisect_edge(p0, p1, 1.0, grid_low - 0.01), rel=1e-9)
    assert high == pytest.approx(bisect_edge(p0, p1, 1.0, grid_high + 0.01), rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0.1, 10), min_size=4, max_size=6),
    st.lists(st.one_of(st.just(0.0), st.floats(0.01, 3), st.floats(-3, -0.01)), min_size=4, max_size=6),
)
def test_every_interval_edge_is_a_change_of_stability(roots, direction):
    """Random P0 with roots at -r (stable at k = 0) and a random P1: inside each interval the
    roots test agrees, and just outside each finite edge it does not. Where floating point cannot
    decide an edge (a six-fold root and a tangent P1), the range is refused with InfeasibleDesign
    (exit 3) and reports no edge to check: hypothesis discards such an example, and fails its health
    check should that become common."""
    from hypothesis import reject

    from cdm_cli.errors import InfeasibleDesign

    p0 = np.poly(-np.asarray(roots))
    p1 = np.zeros(len(p0))
    p1[-len(direction) :] = direction[: len(p0)]
    assume(np.any(p1 != 0))
    try:
        result = stability_range(p0, p1)
    except InfeasibleDesign:
        reject()
    interval = result.containing(0.0)
    assert interval is not None
    for low, high in result.intervals:
        for edge, outward in ((low, -1), (high, 1)):
            if np.isfinite(edge):
                step = 1e-6 * max(1.0, abs(edge))
                assert roots_stable(p0 + (edge - outward * step) * p1)
                assert not roots_stable(p0 + (edge + outward * step) * p1)


def routh_exact(coefficients) -> bool:
    """Reference Hurwitz test written here: Routh's array in fractions.Fraction, no float anywhere.
    Hurwitz iff all n + 1 first-column entries are non-zero and of one sign."""
    from fractions import Fraction

    c = [Fraction(x) for x in coefficients]
    while c and c[0] == 0:
        c.pop(0)
    degree = len(c) - 1
    if degree < 1:
        return False
    width = (len(c) + 1) // 2
    rows = [c[0::2] + [Fraction(0)] * (width - len(c[0::2])), c[1::2] + [Fraction(0)] * (width - len(c[1::2]))]
    for _ in range(degree - 1):
        upper, lower = rows[-2], rows[-1]
        if lower[0] == 0:
            return False
        rows.append(
            [(lower[0] * upper[j + 1] - upper[0] * lower[j + 1]) / lower[0] for j in range(width - 1)] + [Fraction(0)]
        )
    column = [row[0] for row in rows]
    return all(x > 0 for x in column) or all(x < 0 for x in column)


def acc_closed_loop_exact(m1: float, m2: float, k: float):
    """The ACC loop of specs/acc-benchmark-loop.yaml in rationals: the plant's coefficients as the spec's
    expressions give them in doubles (m1*m2, k*(m1 + m2)), times the held controller, exactly."""
    from fractions import Fraction

    ac = [0.018751164134380768, 0.31381080472827333, 0.8377964039278685, 1.0]
    bc = [0.3421199311399777, -0.33246881074734014, 0.5512499799182331, 0.09111569916003864]
    ap = [m1 * m2, 0.0, k * (m1 + m2), 0.0, 0.0]
    product = [Fraction(0)] * 8
    for i, x in enumerate(ac):
        for j, y in enumerate(ap):
            product[i + j] += Fraction(x) * Fraction(y)
    for i, x in enumerate(bc):
        product[4 + i] += Fraction(x) * Fraction(k)
    return product


def test_reference_routh_on_closed_forms():
    """The test's own Routh test: s^3 + 2 s^2 + s + k is Hurwitz iff 0 < k < 2 (2 * 1 > k)."""
    assert routh_exact([1, 2, 1, 1.9]) and not routh_exact([1, 2, 1, 2]) and not routh_exact([1, 2, 1, 2.1])
    assert routh_exact([1, 3, 3, 1]) and not routh_exact([1, -3, 3, -1]) and not routh_exact([1, 0, 1])


@pytest.mark.parametrize(
    "nominal",
    [
        {"m1": 1, "m2": 1, "k": 1},
        {"m1": 1, "m2": 1, "k": 2.7},
        {"m1": 1, "m2": 0.9, "k": 1},
        {"m1": 1.3, "m2": 0.9, "k": 2.7},
    ],
)
@pytest.mark.parametrize("param", ["m1", "m2"])
def test_acc_range_agrees_with_exact_routh_far_out(nominal, param):
    """The ACC benchmark with the held controller: the loop stays Hurwitz as a mass grows without
    bound (the two slow roots tend to 0 from the left, as -0.24/m), which the float roots of the
    jw-axis conditions had turned into boundaries near 1e15 (0.2550526364 < m1 < 1.69816278e+15 and
    the like). Every value from 1e-3 to 1e20 times nominal is in the reported interval iff the
    exact Routh test written here, on the spec's doubles, says Hurwitz."""
    from cdm_cli.api.general import vary_loop

    spec = {
        "parameters": nominal,
        "plant": {"num": ["k"], "den": ["m1*m2", 0, "k*(m1 + m2)", 0, 0]},
        "controller": {
            "Ac": [0.018751164134380768, 0.31381080472827333, 0.8377964039278685, 1.0],
            "Bc": [0.3421199311399777, -0.33246881074734014, 0.5512499799182331, 0.09111569916003864],
        },
    }
    found = vary_loop(spec, param, points=1, stability_range=True).stability_range
    checked = 0
    for value in [nominal[param] * 10.0 ** (j / 2) for j in range(-6, 41)]:
        at = dict(nominal, **{param: value})
        reported = any(lo < value < hi for lo, hi in found.result.intervals)
        assert reported is routh_exact(acc_closed_loop_exact(at["m1"], at["m2"], at["k"])), value
        checked += reported
    assert checked > 10 and found.result.intervals[-1][1] == np.inf


def test_float_edges_the_exact_test_contradicts_are_refused():
    """s^3 + 2 s^2 + s + k in floats has its edge at k = 2; given exact coefficients s^3 + 2 s^2 + 1.5 s + k
    (edge at 2 * 1.5 = 3), the exact checkpoints inside (2, inf) find k = 2.5 stable, so the float
    edges are not the exact range: refused (exit 3), naming the parameter."""
    from fractions import Fraction

    from cdm_cli.errors import InfeasibleDesign

    exact = ([Fraction(1), Fraction(2), Fraction(3, 2), Fraction(0)], [Fraction(0)] * 3 + [Fraction(1)])
    with pytest.raises(InfeasibleDesign, match="stability range of m1 is out of reach of floating point"):
        stability_range([1, 2, 1, 0], [0, 0, 0, 1], exact=exact, name="m1")
    assert stability_range([1, 2, 1.5, 0], [0, 0, 0, 1], exact=exact).intervals == ((0.0, pytest.approx(3.0)),)
