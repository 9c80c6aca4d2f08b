"""CDM design for any SISO plant: solve A_c A_p + B_c B_p = P with assigned ratios (paper 001, eqs. 1, 8, 9).

Formulation. The controller coefficients that are names form the unknown vector
x, so the closed-loop coefficients are affine in x: a = M x + c (M from the
convolutions with A_p and B_p; c from the fixed coefficients). The target is
written with (A.8) as a = a_0 u(p), where a_0 is one more linear unknown and u
depends on at most one nonlinear parameter p:
  - p = tau when tau is not given, u_k = tau^k / prod_{j<k} gamma_j^(k-j);
  - p = 1/gamma_i when gamma_i is `free` (tau given): u_k carries p^(k-i) for k > i;
  - no p when tau is given and every ratio assigned: a linear system.
For fixed p the conditions [M, -u(p)] [x; a_0] = -c are linear (when no
coefficient is fixed the scale is free: a_0 := 1 and M x = u(p)). They hold iff
u(p) lies in the column space of [M, c] (of M when homogeneous): n^T u(p) = 0 for
every left null vector n, one polynomial in p each. Their positive real roots are
the candidates (for the two-mass m-IPD plant this is eq. (32)).

Units. A change of time unit multiplies row k by T^k, a change of gain unit a
column by a constant. So the rows are first put in the time unit omega_0 fitted
to the plant (tau becomes tau omega_0), and rows and columns are balanced by a
least-squares fit of the entries' logarithms, which follows any diagonal
scaling exactly. Each candidate is then polished by Gauss-Newton on the whole
system and kept only if every equation holds to 1e-9 relative to the size of
its terms and the rebuilt P carries the assignment. Nothing is ever
least-squared silently, and no threshold is in absolute units.

Sign. a = a_0 u(p) with u > 0, so every coefficient has the sign of a_0. A
negative a_0 (Ac = l1 s + 1 where l1 s - 1 was meant) is the same controller
Bc/Ac and the same roots: the closed loop is reported as -P, with sign = -1.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Literal, cast

import numpy as np

from ...errors import InfeasibleDesign, SpecError
from ..poly.ratios import characteristic_ratios, is_hurwitz, time_constant

Coefficient = float | str
Numerators = Sequence[float] | Sequence[Sequence[float]]  # B_p, or one B_pk per measured output
Feedbacks = Sequence[Coefficient] | Sequence[Sequence[Coefficient]]  # B_c, or one B_ck per output
_RESIDUAL = 1e-9  # largest residual of an equation, relative to the size of its terms
_RANK = 1e-11  # singular values below this fraction of the largest count as zero (equilibrated)
_CHECK = 1e-7  # the rebuilt closed loop must carry the assigned ratios to this relative accuracy


@dataclass(frozen=True)
class Solution:
    parameter: float | None  # tau or 1/gamma_i found, None when none was unknown
    tau: float
    controller: dict[str, float]
    coefficients: tuple[float, ...]  # closed loop P, highest first, sign normalized: every one > 0
    gamma: tuple[float, ...]
    stable: bool
    prefilter: float | None  # B_a = (A_c A_p + B_c B_p)(0)/B_p(0) for zero steady-state error
    positive: bool  # every coefficient of P > 0 (always, after the sign normalization)
    sign: int = 1  # A_c A_p + B_c B_p = sign * P
    scale: float | None = None  # lambda of P = lambda * target, for a target polynomial


@dataclass(frozen=True)
class Structure:
    equations: int
    unknowns: list[str]
    kind: str  # determined, under-determined, over-determined
    detail: str
    full_order: bool


@dataclass(frozen=True)
class SolveResult:
    structure: Structure
    solutions: tuple[Solution, ...]
    rejected: tuple[str, ...]  # candidates dropped, and why


def _names(*polynomials: Sequence[Coefficient]) -> list[str]:
    names: list[str] = []
    for polynomial in polynomials:
        for c in polynomial:
            if isinstance(c, str) and c not in names:
                names.append(c)
    return names


def _affine(polynomial: Sequence[Coefficient], names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """A polynomial with named coefficients as (matrix, constant), ascending powers."""
    ascending = list(polynomial)[::-1]
    matrix = np.zeros((len(ascending), len(names)))
    constant = np.zeros(len(ascending))
    for k, c in enumerate(ascending):
        if isinstance(c, str):
            matrix[k, names.index(c)] = 1.0
        else:
            constant[k] = float(c)
    return matrix, constant


def _convolve_columns(
    matrix: np.ndarray, constant: np.ndarray, factor_ascending: np.ndarray, size: int
) -> tuple[np.ndarray, np.ndarray]:
    out_m = np.zeros((size, matrix.shape[1]))
    out_c = np.zeros(size)
    for j, f in enumerate(factor_ascending):
        out_m[j : j + matrix.shape[0]] += f * matrix
        out_c[j : j + constant.size] += f * constant
    return out_m, out_c


def channels(bp: Numerators, bc: Feedbacks) -> list[tuple[Sequence[float], Sequence[Coefficient]]]:
    """The (B_pk, B_ck) pairs: one numerator and its feedback polynomial per measured output.

    bp and bc are either one polynomial each (one output) or equally long lists of them
    (several outputs, P = A_c A_p + sum_k B_ck B_pk, cdmtb's g2c with a list of B_p).
    """
    if len(bp) and isinstance(bp[0], (list, tuple, np.ndarray)):
        if len(bp) != len(bc):
            raise InfeasibleDesign(f"{len(bp)} plant numerators but {len(bc)} feedback polynomials")
        # the shape is told by bp's first entry: lists of polynomials, by output
        return list(zip(cast(Sequence[Sequence[float]], bp), cast(Sequence[Sequence[Coefficient]], bc)))
    return [(cast(Sequence[float], bp), cast(Sequence[Coefficient], bc))]


def closed_loop_affine(
    ap: Sequence[float], bp: Numerators, ac: Sequence[Coefficient], bc: Feedbacks
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """M, c and the unknown names with P = A_c A_p + sum_k B_ck B_pk = M x + c (ascending)."""
    pairs = channels(bp, bc)
    names = _names(ac, *(b for _, b in pairs))
    ap_a = np.asarray(ap, float)[::-1]
    size = max([len(ac) + ap_a.size - 1] + [len(b) + len(n) - 1 for n, b in pairs])
    m, c = _convolve_columns(*_affine(ac, names), ap_a, size)
    for numerator, feedback in pairs:
        mk, ck = _convolve_columns(*_affine(feedback, names), np.asarray(numerator, float)[::-1], size)
        m, c = m + mk, c + ck
    while m.shape[0] > 1 and not m[-1].any() and c[-1] == 0:  # leading powers that vanish
        m, c = m[:-1], c[:-1]
    return m, c, names


def _target_column(
    degree: int, gamma: Sequence[float | None], tau: float | None
) -> tuple[np.ndarray, np.ndarray, str | None]:
    """u_k = coefficient * p^exponent for k = 0..degree, and which unknown p stands for."""
    free = [i for i, g in enumerate(gamma, start=1) if g is None]
    if tau is None and free:
        raise InfeasibleDesign(
            f"tau and gamma_{free[0]} are both unknown: two nonlinear conditions; give tau, or assign gamma_{free[0]}"
        )
    if len(free) > 1:
        raise InfeasibleDesign(
            f"more than one free ratio ({', '.join(f'gamma_{i}' for i in free)}): give tau and assign all but one"
        )
    coefficient = np.ones(degree + 1)
    exponent = np.zeros(degree + 1, dtype=int)
    for k in range(1, degree + 1):
        if tau is None:
            exponent[k] = k
        else:
            coefficient[k] = tau**k
        for j in range(1, k):
            g = gamma[j - 1]
            if g is None:
                exponent[k] += k - j
            else:
                coefficient[k] /= g ** (k - j)
    parameter = "tau" if tau is None else (f"1/gamma_{free[0]}" if free else None)
    return coefficient, exponent, parameter


def _time_scale(m: np.ndarray, c: np.ndarray, tau: float | None) -> float:
    """omega_0 that balances the rows: log|[M c]_kj| = o_j - k log omega_0, least squares over the nonzero entries.

    A new time unit multiplies row k by T^k and a new gain unit a column by a constant, so omega_0 follows
    both exactly. Without any slope information (monomial plants) the given tau sets the unit.
    """
    augmented = np.column_stack((m, c))
    rows, cols = np.nonzero(augmented)
    design = np.zeros((rows.size, augmented.shape[1] + 1))
    design[np.arange(rows.size), cols] = 1.0
    design[:, -1] = -rows
    if rows.size == 0 or np.linalg.matrix_rank(design) < np.linalg.matrix_rank(design[:, :-1]) + 1:
        return 1.0 / tau if tau else 1.0
    fit = np.linalg.lstsq(design, np.log(np.abs(augmented[rows, cols])), rcond=None)[0]
    return float(np.exp(fit[-1]))


def _scaled_lstsq(a: np.ndarray, b: np.ndarray, row_size: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """a y = b by least squares on the equilibrated system; returns y and min/max singular value.

    Rows are divided by row_size (the size of their terms) when given, else [a | b] is balanced (scaling
    b is scaling y): the unknowns may differ by many orders of magnitude.
    """
    if row_size is not None:
        w, d, db = 1.0 / np.where(row_size > 0, row_size, 1.0), np.ones(a.shape[1]), 1.0
    else:
        w, d = _balance(np.column_stack((a, b)))
        d, db = d[:-1], d[-1]
    aw = a * w[:, None] * d
    norms = np.max(np.abs(aw), axis=0, initial=0.0)  # not the 2-norm: its squares leave floating point
    d = d / np.where(norms > 0, norms, 1.0)
    aw = a * w[:, None] * d
    z, *_ = np.linalg.lstsq(aw, b * w * db, rcond=None)
    singular = np.linalg.svd(aw, compute_uv=False)
    spread = float(singular[-1] / singular[0]) if singular.size and singular[0] > 0 else 0.0
    if a.shape[0] < a.shape[1]:
        spread = 0.0
    return z * d / db, spread


def _balance(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row and column scales r, d with log|r_k a_kj d_j| = 0 in the least-squares sense over the nonzero
    entries. The fitted values are unique, so inputs that differ by diagonal scalings (time and gain units)
    give the same balanced matrix, unlike iterative max-equilibration on a sparse pattern."""
    rows, cols = np.nonzero(a)
    r, d = np.ones(a.shape[0]), np.ones(a.shape[1])
    if rows.size == 0:
        return r, d
    design = np.zeros((rows.size, a.shape[0] + a.shape[1]))
    design[np.arange(rows.size), rows] = 1.0
    design[np.arange(rows.size), a.shape[0] + cols] = 1.0
    fit = np.linalg.lstsq(design, -np.log(np.abs(a[rows, cols])), rcond=None)[0]
    return np.exp(fit[: a.shape[0]]), np.exp(fit[a.shape[0] :])


def _left_null(a: np.ndarray) -> np.ndarray:
    """Columns spanning {n : n^T a = 0} of an equilibrated matrix."""
    if a.shape[1] == 0:
        return np.eye(a.shape[0])
    u, singular, _ = np.linalg.svd(a, full_matrices=True)
    rank = int(np.sum(singular > _RANK * singular[0])) if singular.size and singular[0] > 0 else 0
    return u[:, rank:]


def _equilibrated(m: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row weights and column scales that balance [M c] (see _balance)."""
    return _balance(np.column_stack((m, c)))


def _candidates(
    m: np.ndarray, c: np.ndarray, coefficient: np.ndarray, exponent: np.ndarray, homogeneous: bool
) -> list[float]:
    """Positive real p with u(p) in the column space of [M c] (of M when homogeneous): roots of n^T u(p)."""
    r, col = _balance(np.column_stack((m, c, coefficient)))  # u(1) too: its rows are weighed alike
    basis = (m * r[:, None]) * col[:-2] if homogeneous else np.column_stack((m, c)) * r[:, None] * col[:-1]
    weights = r * coefficient
    roots: list[float] = []
    for n in _left_null(basis).T:
        poly, scale = np.zeros(exponent.max() + 1), np.zeros(exponent.max() + 1)
        np.add.at(poly, exponent, n * weights)
        np.maximum.at(scale, exponent, np.abs(weights))
        poly[np.abs(poly) <= 1e-12 * scale] = 0.0  # rounding in n (about eps |weight|), not a term
        high_first = np.trim_zeros(poly[::-1], "f")
        if high_first.size < 2:
            continue
        found = np.roots(high_first)
        roots.extend(float(x) for x in found[(np.abs(found.imag) <= 1e-6 * np.abs(found)) & (found.real > 0)].real)
    return sorted(roots)


def _target(coefficient: np.ndarray, exponent: np.ndarray, p: float | None) -> tuple[np.ndarray, np.ndarray]:
    if p is None:
        return coefficient, np.zeros_like(coefficient)
    return coefficient * p**exponent, coefficient * exponent * p ** np.maximum(exponent - 1, 0)


@dataclass(frozen=True)
class _Refined:
    x: np.ndarray
    a0: float
    p: float | None
    residual: float  # max over equations of |residual| / size of its terms
    spread: float  # min/max singular value of the equilibrated linear part


def _refine(
    m: np.ndarray, c: np.ndarray, coefficient: np.ndarray, exponent: np.ndarray, homogeneous: bool, p: float | None
) -> _Refined:
    """The linear solution at p, then Gauss-Newton on M x + c = a0 u(p) in (x, a0, p), rows weighted by
    the size of their terms, columns equilibrated. homogeneous: a0 is not an unknown but 1."""
    n = m.shape[1]

    def linear(p: float | None) -> tuple[np.ndarray, np.ndarray]:
        u, du = _target(coefficient, exponent, p)
        return (m, u - c) if homogeneous else (np.column_stack((m, -u)), -c)

    def evaluate(y: np.ndarray, p: float | None) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        x, a0 = (y, 1.0) if homogeneous else (y[:n], y[n])
        u, du = _target(coefficient, exponent, p)
        f = m @ x + c - a0 * u
        size = np.abs(m) @ np.abs(x) + np.abs(c) + abs(a0) * np.abs(u)
        return f, size, a0, du

    def measure(f: np.ndarray, size: np.ndarray) -> float:
        active = size > 0
        return float(np.max(np.abs(f[active]) / size[active])) if active.any() else 0.0

    system, rhs = linear(p)
    y, _ = _scaled_lstsq(system, rhs)
    f, size, a0, du = evaluate(y, p)
    best = measure(f, size)
    for _ in range(60 if p is not None else 3):
        if best < 1e-15 or not np.all(np.isfinite(y)):
            break
        system, _ = linear(p)
        jacobian = system if p is None else np.column_stack((system, -a0 * du))
        step, _ = _scaled_lstsq(jacobian, -f, row_size=np.where(size > 0, size, 1.0))
        for _ in range(12):  # halve the step until the relative residual falls
            y_new = y + step[: y.size]
            p_new = p if p is None else p + step[-1]
            if p_new is None or p_new > 0:
                f_new, size_new, a0_new, du_new = evaluate(y_new, p_new)
                value = measure(f_new, size_new)
                if value < best:
                    break
            step = step / 2
        else:
            break
        y, p, f, size, a0, du, best = y_new, p_new, f_new, size_new, a0_new, du_new, value
    system, _ = linear(p)
    _, spread = _scaled_lstsq(system, np.zeros(system.shape[0]), row_size=np.where(size > 0, size, 1.0))
    return _Refined(y if homogeneous else y[:n], a0, p, best, spread)


def _relative_residual(m: np.ndarray, c: np.ndarray, x: np.ndarray, target: np.ndarray) -> float:
    f = m @ x + c - target
    size = np.abs(m) @ np.abs(x) + np.abs(c) + np.abs(target)
    active = size > 0
    return float(np.max(np.abs(f[active]) / size[active])) if active.any() else 0.0


def _exact_target_solution(
    m: np.ndarray, c: np.ndarray, t: np.ndarray, scale: float | None
) -> tuple[np.ndarray, float] | Literal[False] | None:
    """M x + c = lambda t (ascending rows; lambda = scale when given, else an unknown) solved by Gaussian
    elimination in rationals on the doubles given: (x, lambda) as floats when the solution is unique,
    False when the equations are inconsistent, None when they leave unknowns free."""
    from fractions import Fraction

    rows, columns = m.shape[0], m.shape[1] + (0 if scale is not None else 1)
    a = [
        [Fraction(float(v)) for v in m[i]]
        + ([] if scale is not None else [-Fraction(float(t[i]))])
        + [(Fraction(float(scale)) * Fraction(float(t[i])) if scale is not None else 0) - Fraction(float(c[i]))]
        for i in range(rows)
    ]
    pivots: list[int] = []
    row = 0
    for column in range(columns):
        found = next((i for i in range(row, rows) if a[i][column] != 0), None)
        if found is None:
            continue
        a[row], a[found] = a[found], a[row]
        pivot = a[row][column]
        a[row] = [v / pivot for v in a[row]]
        for i in range(rows):
            if i != row and a[i][column] != 0:
                factor = a[i][column]
                a[i] = [v - factor * w for v, w in zip(a[i], a[row])]
        pivots.append(column)
        row += 1
    if any(all(v == 0 for v in a[i][:-1]) and a[i][-1] != 0 for i in range(rows)):
        return False
    if len(pivots) < columns:
        return None
    values = [float(a[i][-1]) for i in range(columns)]
    x = np.array(values[: m.shape[1]])
    return x, (float(scale) if scale is not None else values[-1])


def _fixed_relations(m: np.ndarray, c: np.ndarray) -> list[str]:
    """What the plant and the fixed controller coefficients force, whatever the unknowns: coefficients
    a_k with a zero row of M, and the linear relations n^T a = n^T c (n^T M = 0) among the others."""
    fixed = [k for k in range(m.shape[0]) if not m[k].any()]
    out = []
    if fixed:
        out.append(
            "the plant and the fixed controller coefficients fix "
            + ", ".join(f"a{k} = {c[k]:.6g}" for k in reversed(fixed))
        )
    free_rows = [k for k in range(m.shape[0]) if m[k].any()]
    if not free_rows:
        return out
    r, col = _equilibrated(m[free_rows], c[free_rows])
    for balanced in _reduced(_left_null(m[free_rows] * r[:, None] * col[:-1]).T):
        involved = np.flatnonzero(np.abs(balanced) > 1e-12 * np.max(np.abs(balanced)))  # in balanced rows
        n = np.zeros_like(balanced)
        n[involved] = balanced[involved] * r[involved]  # back to the unscaled rows, a_k itself
        n /= n[involved[0]]
        terms = [(n[i], free_rows[i]) for i in involved]
        value = float(n @ c[free_rows])
        if abs(value) <= 1e-12 * float(np.abs(n) @ np.abs(c[free_rows])):
            value = 0.0  # rounding of terms that cancel
        if len(terms) == 2 and value == 0:
            (p, i), (q, j) = terms
            out.append(f"a{j}/a{i} = {-p / q:.6g} whatever the unknowns")
        else:
            out.append(f"{_combination(terms)} = {value:.6g} whatever the unknowns")
    return out


def _combination(terms: list[tuple[float, int]]) -> str:
    """8 a6 - 3 a5 + a3, highest power first."""
    text = ""
    for w, k in sorted(terms, key=lambda t: -t[1]):
        size = "" if abs(abs(w) - 1) < 1e-12 else f"{abs(w):.6g} "
        text += (("-" if w < 0 else "") if not text else (" - " if w < 0 else " + ")) + f"{size}a{k}"
    return text


def _reduced(null: np.ndarray) -> np.ndarray:
    """Reduced row echelon form of the rows of `null`: each relation then involves few coefficients."""
    a = np.array(null, dtype=float)
    row = 0
    for column in range(a.shape[1]):
        if row >= a.shape[0]:
            break
        pivot = row + int(np.argmax(np.abs(a[row:, column])))
        if abs(a[pivot, column]) <= 1e-10 * np.max(np.abs(a)):
            continue
        a[[row, pivot]] = a[[pivot, row]]
        a[row] /= a[row, column]
        for other in range(a.shape[0]):
            if other != row:
                a[other] -= a[other, column] * a[row]
        row += 1
    return a[:row]


def _structure(
    ac: Sequence[Coefficient],
    bc: Feedbacks,
    ap: Sequence[float],
    unknowns: list[str],
    equations: int,
    parameter: str | None,
) -> Structure:
    excess = equations - len(unknowns)
    kind = "determined" if excess == 0 else ("over-determined" if excess > 0 else "under-determined")
    detail = {
        "determined": "as many coefficient equations as unknowns",
        "over-determined": f"{excess} more equation(s) than unknowns: solutions exist only where they agree",
        "under-determined": f"{-excess} unknown(s) left free" + (": give tau" if parameter == "tau" else ""),
    }[kind]
    # Full order: deg A_c = deg B_c = deg A_p - 1 with every coefficient unknown (A_c may be monic),
    # so that M is the Sylvester matrix of A_p and B_p: the pole-placement case.
    # (several outputs: bc is a list of lists, never full order in this sense)
    full_order = (
        len(ac) == len(bc) == len(ap) - 1
        and all(isinstance(x, str) for x in bc)
        and all(isinstance(x, str) for x in ac[1:])
    )
    return Structure(equations, unknowns, kind, detail, bool(full_order))


def solve(
    ap: Sequence[float],
    bp: Numerators,
    ac: Sequence[Coefficient],
    bc: Feedbacks,
    gamma: Sequence[float | None],
    tau: float | None = None,
) -> SolveResult:
    """Every real solution of A_c A_p + B_c B_p = a_0 u(p) with the assigned ratios (module docstring).

    No exact solution raises InfeasibleDesign saying what the structure forces (which coefficients the
    plant and the fixed controller coefficients fix, and the tau or ratio that would agree with them).
    """
    with _floating_point():
        result, m, c, reasons = _solve(ap, bp, ac, bc, gamma, tau)
        if result.solutions:
            return result
        raise InfeasibleDesign(_explain(ap, bp, ac, bc, gamma, tau, m, c, reasons))


@contextlib.contextmanager
def _floating_point() -> Iterator[None]:
    """Overflow and invalid operations raise; they become InfeasibleDesign (exit 3), never a number."""
    try:
        with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
            yield
    except (FloatingPointError, OverflowError, ZeroDivisionError) as error:
        kind = "overflow" if isinstance(error, OverflowError) else str(error)
        raise InfeasibleDesign(
            f"the numbers leave floating point ({kind}): check the plant's units, the ratios and tau"
        ) from None


def _solve(
    ap: Sequence[float],
    bp: Numerators,
    ac: Sequence[Coefficient],
    bc: Feedbacks,
    gamma: Sequence[float | None],
    tau: float | None,
) -> tuple[SolveResult, np.ndarray, np.ndarray, list[str]]:
    m, c, names = closed_loop_affine(ap, bp, ac, bc)
    if not (np.all(np.isfinite(m)) and np.all(np.isfinite(c))):
        raise InfeasibleDesign("the plant coefficients leave floating point (non-finite products)")
    degree = m.shape[0] - 1
    if len(gamma) != degree - 1:
        raise SpecError(
            f"gamma: the closed loop has degree {degree}, so it has {degree - 1} ratio{'s' if degree != 2 else ''}; "
            f"gamma lists {len(gamma)}"
        )
    omega0 = _time_scale(m, c, tau)
    powers = omega0 ** np.arange(degree + 1)
    if not (np.all(np.isfinite(powers)) and np.all(powers > 0)):
        raise InfeasibleDesign(f"the plant's time scale {omega0:.3g} rad/s leaves floating point at degree {degree}")
    ms, cs = m * powers[:, None], c * powers  # rows in the time unit 1/omega_0
    coefficient, exponent, parameter = _target_column(degree, gamma, None if tau is None else tau * omega0)
    homogeneous = not c.any()  # no fixed coefficient: the scale is free, a0 := 1
    unknowns = names + ([] if homogeneous else ["a0"]) + ([parameter] if parameter else [])
    structure = _structure(ac, bc, ap, unknowns, degree + 1, parameter)
    if structure.kind == "under-determined":
        raise InfeasibleDesign(
            f"under-determined: {structure.detail} (unknowns {', '.join(unknowns)}; {structure.equations} equations)"
        )

    candidates: Sequence[float | None] = (
        [None] if parameter is None else _candidates(ms, cs, coefficient, exponent, homogeneous)
    )
    unit = omega0 if parameter == "tau" else 1.0  # p in the scaled rows = p * unit
    refined: list[_Refined] = []
    overflowed: list[str] = []
    for p in candidates:
        try:
            r = _refine(ms, cs, coefficient, exponent, homogeneous, p)
        except (FloatingPointError, OverflowError, ZeroDivisionError):
            where = "" if p is None else f"{parameter} = {p / (omega0 if parameter == 'tau' else 1.0):.10g}: "
            overflowed.append(where + "the solution leaves floating point")
            continue
        if all(r.p is None or other.p is None or abs(r.p - other.p) > 1e-9 * abs(r.p) for other in refined):
            refined.append(r)
    if not refined:
        return (
            SolveResult(structure, (), ()),
            m,
            c,
            overflowed or [f"no positive real {parameter} makes the coefficient equations consistent"],
        )
    solutions, rejected = _checked_solutions(refined, m, c, bp, bc, gamma, tau, names, parameter, unit)
    return SolveResult(structure, tuple(solutions), tuple(overflowed + rejected)), m, c, overflowed + rejected


def _checked_solutions(
    refined: list[_Refined],
    m: np.ndarray,
    c: np.ndarray,
    bp: Numerators,
    bc: Feedbacks,
    gamma: Sequence[float | None],
    tau: float | None,
    names: list[str],
    parameter: str | None,
    unit: float,
) -> tuple[list[Solution], list[str]]:
    """(the refined candidates that are solutions, why each other one is rejected): finite, of full rank,
    consistent, a0 != 0, closed-loop coefficients of one sign, and the rebuilt loop meets the assignment."""
    solutions: list[Solution] = []
    rejected: list[str] = []
    bp0 = float(np.asarray(channels(bp, bc)[0][0], float)[-1])  # the reference acts on the first output
    assigned = [(i, g) for i, g in enumerate(gamma) if g is not None]
    for r in sorted(refined, key=lambda r: -1.0 if r.p is None else r.p):
        p = None if r.p is None else r.p / unit
        label = "" if p is None else f"{parameter} = {p:.10g}: "
        if not (np.all(np.isfinite(r.x)) and np.isfinite(r.a0) and np.isfinite(r.residual)):
            rejected.append(label + "the solution leaves floating point")
            continue
        if not r.spread >= _RANK:
            rejected.append(label + "the coefficient equations do not fix every unknown (rank deficient)")
            continue
        if r.residual > _RESIDUAL:
            rejected.append(label + f"the coefficient equations are inconsistent (relative residual {r.residual:.2g})")
            continue
        if r.a0 == 0:
            rejected.append(label + "the closed loop vanishes (a0 = 0)")
            continue
        actual = (m @ r.x + c)[::-1]  # A_c A_p + B_c B_p in the plant's own units
        sign = 1 if r.a0 > 0 else -1
        closed = sign * actual
        if not np.all(closed > 0):
            rejected.append(label + "gives closed-loop coefficients of both signs, so no ratios exist")
            continue
        ratios = characteristic_ratios(closed)
        tau_found = float(time_constant(closed))  # one polynomial: a float
        off = [abs(ratios[i] / g - 1) for i, g in assigned] + ([abs(tau_found / tau - 1)] if tau else [])
        if off and max(off) > _CHECK:
            rejected.append(label + f"the rebuilt closed loop misses the assignment by {max(off):.2g} (accuracy lost)")
            continue
        solutions.append(
            Solution(
                parameter=p,
                tau=tau_found,
                controller=dict(zip(names, map(float, r.x))),
                coefficients=tuple(float(v) for v in closed),
                gamma=tuple(float(g) for g in ratios),
                stable=is_hurwitz(closed),
                prefilter=float(actual[-1] / bp0) if bp0 != 0 else None,
                positive=True,
                sign=sign,
            )
        )
    return solutions, rejected


def _explain(
    ap: Sequence[float],
    bp: Numerators,
    ac: Sequence[Coefficient],
    bc: Feedbacks,
    gamma: Sequence[float | None],
    tau: float | None,
    m: np.ndarray,
    c: np.ndarray,
    reasons: list[str],
) -> str:
    """Why no exact solution exists: what the structure fixes, and the tau or ratio that agrees with it.

    Every tau or ratio suggested is one that was solved for and checked, never an estimate.
    """
    facts = "; ".join(_fixed_relations(m, c))
    free = [i for i, g in enumerate(gamma) if g is None]
    hints: list[str] = []
    if tau is not None and not free:
        implied = _quiet(ap, bp, ac, bc, gamma, None)
        if implied:
            taus = ", ".join(f"{s.tau:.12g}" for s in implied)
            facts += (", so " if facts else "with these ratios ") + (
                f"tau = {taus}" if len(implied) == 1 else f"tau is one of {taus}"
            )
            hints.append(f"give `tau: {implied[0].tau:.12g}`")
        for i in range(len(gamma)):
            opened: list[float | None] = list(gamma)
            opened[i] = None
            found = _quiet(ap, bp, ac, bc, opened, tau)
            if found:
                verdict = "" if found[0].stable else ", unstable"
                roots = np.roots(found[0].coefficients)
                if abs(np.max(roots.real / np.abs(roots))) <= 1e-6:  # Routh on rounded floats cannot decide
                    verdict = ", at the stability limit"
                hints.append(f"free gamma_{i + 1} (then {found[0].gamma[i]:.6g}{verdict})")
        if not hints:
            hints.append("make another controller coefficient a name")
    elif tau is None:
        forced = _pairs(m, c, gamma)
        facts = "; ".join(([facts] if facts else []) + forced)
        hints.append("free a ratio (with tau given) or make another controller coefficient a name")
    else:
        hints.append(
            f"no positive gamma_{free[0] + 1} agrees with them at tau = {tau:.6g}: change tau, or make "
            "another controller coefficient a name"
        )
    text = "no exact solution" + (": " + facts if facts else "")
    text += ("; " if facts else ": ") + " or ".join(hints)
    if facts:  # the structure says why; the residuals of each candidate add nothing
        reasons = [r for r in reasons if "inconsistent" not in r and "no positive real" not in r]
    return text + (" (" + "; ".join(reasons) + ")" if reasons else "")


def _quiet(
    ap: Sequence[float],
    bp: Numerators,
    ac: Sequence[Coefficient],
    bc: Feedbacks,
    gamma: Sequence[float | None],
    tau: float | None,
) -> tuple[Solution, ...]:
    try:
        return _solve(ap, bp, ac, bc, gamma, tau)[0].solutions
    except InfeasibleDesign:
        return ()


def _pairs(m: np.ndarray, c: np.ndarray, gamma: Sequence[float | None]) -> list[str]:
    """The tau that each pair of consecutive fixed coefficients forces: a_j/a_i = tau^(j-i) u_j(1)/u_i(1),
    with u from (A.8)."""
    fixed = [k for k in range(m.shape[0]) if not m[k].any()]
    out = [f"a{k} = 0 is fixed, so the ratios do not exist" for k in fixed if c[k] == 0]
    fixed = [k for k in fixed if c[k] != 0]
    coefficient, _, _ = _target_column(m.shape[0] - 1, gamma, 1.0)
    for i, j in zip(fixed, fixed[1:]):
        if c[i] * c[j] < 0:
            out.append(f"a{j} and a{i} have opposite signs, so no closed loop with positive ratios has them")
        else:
            forced = (c[j] / c[i] * coefficient[i] / coefficient[j]) ** (1.0 / (j - i))
            out.append(f"a{j} and a{i} force tau = {forced:.6g}")
    return out


def solve_target(
    ap: Sequence[float],
    bp: Numerators,
    ac: Sequence[Coefficient],
    bc: Feedbacks,
    target: Sequence[float],
    a0: float | None = None,
) -> SolveResult:
    """A_c A_p + B_c B_p = lambda * target, lambda unknown unless a0 fixes P(0).

    Linear in (x, lambda); with no fixed coefficient and no a0 the scale is free and lambda := 1. Solved
    like the ratio case: time unit fitted to the plant, equilibrated, residuals relative to the terms.
    """
    with _floating_point():
        return _solve_target(ap, bp, ac, bc, target, a0)


def _solve_target(
    ap: Sequence[float],
    bp: Numerators,
    ac: Sequence[Coefficient],
    bc: Feedbacks,
    target: Sequence[float],
    a0: float | None,
) -> SolveResult:
    m, c, names = closed_loop_affine(ap, bp, ac, bc)
    if not (np.all(np.isfinite(m)) and np.all(np.isfinite(c))):
        raise InfeasibleDesign("the plant coefficients leave floating point (non-finite products)")
    t = np.trim_zeros(np.asarray(target, float), "f")[::-1]  # ascending
    degree = m.shape[0] - 1
    if t.size - 1 != degree:
        raise SpecError(
            f"target_polynomial: the closed loop has degree {degree}; target_polynomial has degree {t.size - 1}"
        )
    omega0 = _time_scale(m, c, None)
    powers = omega0 ** np.arange(degree + 1)
    if not (np.all(np.isfinite(powers)) and np.all(powers > 0)):
        raise InfeasibleDesign(f"the plant's time scale {omega0:.3g} rad/s leaves floating point at degree {degree}")
    ms, cs = m * powers[:, None], c * powers
    fixed_scale = a0 is not None or not c.any()
    scale = (a0 / t[0]) if a0 is not None else 1.0
    unknowns = names + ([] if fixed_scale else ["lambda"])
    structure = _structure(ac, bc, ap, unknowns, degree + 1, None)
    if structure.kind == "under-determined":
        raise InfeasibleDesign(
            f"under-determined: {structure.detail} (unknowns {', '.join(unknowns)}; {structure.equations} equations)"
        )
    r = _refine(
        ms, cs, scale * t * powers if fixed_scale else t * powers, np.zeros(t.size, dtype=int), fixed_scale, None
    )
    lam = scale if fixed_scale else r.a0
    if not (np.all(np.isfinite(r.x)) and np.isfinite(lam) and np.isfinite(r.residual)):
        raise InfeasibleDesign("the solution leaves floating point")
    if not r.spread >= _RANK:
        # Rounding cannot tell a rank-deficient system from a badly scaled one ([1e-100, ..., 1e100]):
        # Gaussian elimination in rationals on the same doubles decides, and solves a full-rank one.
        exact = _exact_target_solution(m, c, t, scale if fixed_scale else None)
        if exact is None:
            raise InfeasibleDesign("the coefficient equations do not fix every unknown (rank deficient)")
        if exact is False:
            facts = "; ".join(_fixed_relations(m, c))
            raise InfeasibleDesign(
                "no exact solution: "
                + (
                    facts + ", and no lambda times the target satisfies that"
                    if facts
                    else "the coefficient equations are inconsistent (exactly, in rational arithmetic)"
                )
            )
        x, lam = exact
        r = _Refined(x, lam, None, _relative_residual(m, c, x, lam * t), r.spread)
    if r.residual > _RESIDUAL or lam == 0:
        facts = "; ".join(_fixed_relations(m, c))
        raise InfeasibleDesign(
            "no exact solution: "
            + (
                facts + ", and the target does not satisfy them"
                if facts
                else f"the coefficient equations are inconsistent (relative residual {r.residual:.2g})"
            )
        )
    actual = (m @ r.x + c)[::-1]
    sign = 1 if lam > 0 else -1
    closed = sign * actual
    off = float(np.max(np.abs(actual[::-1] / (lam * t) - 1)))
    if off > _CHECK:
        raise InfeasibleDesign(f"the rebuilt closed loop misses the target by {off:.2g} (accuracy lost)")
    bp0 = float(np.asarray(channels(bp, bc)[0][0], float)[-1])  # the reference acts on the first output
    solution = Solution(
        parameter=None,
        tau=float(time_constant(closed)),  # one polynomial: a float
        controller=dict(zip(names, map(float, r.x))),
        coefficients=tuple(float(v) for v in closed),
        gamma=tuple(float(g) for g in characteristic_ratios(closed)),
        stable=is_hurwitz(closed),
        prefilter=float(actual[-1] / bp0) if bp0 != 0 else None,
        positive=True,
        sign=sign,
        scale=float(lam),
    )
    return SolveResult(structure, (solution,), ())
