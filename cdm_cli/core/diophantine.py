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
coefficient is fixed the scale is free: a_0 := 1 and M x = u(p)). With more
equations than linear unknowns, every full-size row minor of the augmented
matrix vanishes at a solution. Only the column u(p) depends on p, so each
minor is a polynomial in p whose coefficients are the cofactors of that
column: its positive real roots are the candidates (for the two-mass m-IPD
plant this is eq. (32)). Each candidate is solved and kept only if the whole
system holds to 1e-9; nothing is ever least-squared silently.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from ..errors import InfeasibleDesign
from .ratios import characteristic_ratios, is_hurwitz, time_constant

Coefficient = Union[float, str]
_RESIDUAL = 1e-9


@dataclass(frozen=True)
class Solution:
    parameter: float | None  # tau or 1/gamma_i found, None when none was unknown
    tau: float
    controller: dict[str, float]
    coefficients: tuple[float, ...]  # closed loop, highest first
    gamma: tuple[float, ...]
    stable: bool
    prefilter: float | None  # B_a = P(0)/B_p(0) for zero steady-state error
    positive: bool  # every closed-loop coefficient > 0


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


def _convolve_columns(matrix: np.ndarray, constant: np.ndarray, factor_ascending: np.ndarray, size: int):
    out_m = np.zeros((size, matrix.shape[1]))
    out_c = np.zeros(size)
    for j, f in enumerate(factor_ascending):
        out_m[j : j + matrix.shape[0]] += f * matrix
        out_c[j : j + constant.size] += f * constant
    return out_m, out_c


def closed_loop_affine(ap: Sequence[float], bp: Sequence[float], ac: Sequence[Coefficient], bc: Sequence[Coefficient]):
    """M, c and the unknown names with P = A_c A_p + B_c B_p = M x + c (ascending)."""
    names = _names(ac, bc)
    ap_a, bp_a = np.asarray(ap, float)[::-1], np.asarray(bp, float)[::-1]
    size = max(len(ac) + ap_a.size - 1, len(bc) + bp_a.size - 1)
    m1, c1 = _convolve_columns(*_affine(ac, names), ap_a, size)
    m2, c2 = _convolve_columns(*_affine(bc, names), bp_a, size)
    m, c = m1 + m2, c1 + c2
    while m.shape[0] > 1 and not m[-1].any() and c[-1] == 0:  # leading powers that vanish
        m, c = m[:-1], c[:-1]
    return m, c, names


def _target_column(degree: int, gamma: Sequence[float | None], tau: float | None):
    """u_k = coefficient * p^exponent for k = 0..degree, and which unknown p stands for."""
    free = [i for i, g in enumerate(gamma, start=1) if g is None]
    if tau is None and free:
        raise InfeasibleDesign(
            f"tau and gamma_{free[0]} are both unknown: two nonlinear conditions; give tau, or assign gamma_{free[0]}"
        )
    if len(free) > 1:
        raise InfeasibleDesign(f"more than one free ratio ({', '.join(f'gamma_{i}' for i in free)}): give tau and "
                               "assign all but one")
    coefficient = np.ones(degree + 1)
    exponent = np.zeros(degree + 1, dtype=int)
    for k in range(1, degree + 1):
        if tau is None:
            exponent[k] = k
        else:
            coefficient[k] = tau**k
        for j in range(1, k):
            if gamma[j - 1] is None:
                exponent[k] += k - j
            else:
                coefficient[k] /= gamma[j - 1] ** (k - j)
    parameter = "tau" if tau is None else (f"1/gamma_{free[0]}" if free else None)
    return coefficient, exponent, parameter


def _augmented(m: np.ndarray, c: np.ndarray, u: np.ndarray, homogeneous: bool):
    """The linear system in y and its augmented matrix [A | rhs]; u fills the one column that depends on p.

    Non-homogeneous: [M, -u] [x; a0] = -c. Homogeneous (no fixed coefficient, so the scale is
    free): a0 := 1 and M x = u.
    """
    if homogeneous:
        return m, u, np.column_stack((m, u))
    system = np.column_stack((m, -u))
    return system, -c, np.column_stack((system, -c))


def _consistency_polynomials(m, c, coefficient, exponent, homogeneous: bool):
    """Every full-size row minor of the augmented matrix as a polynomial in p (ascending).

    Only the column of u depends on p, and it is linear in u_k = coefficient_k p^exponent_k,
    so each minor is sum_k u_k * cofactor_k: the cofactors are its coefficients.
    """
    _, _, template = _augmented(m, c, np.zeros(m.shape[0]), homogeneous)
    column = m.shape[1]  # where u sits, in both forms
    sign_u = 1.0 if homogeneous else -1.0
    size = template.shape[1]
    polynomials = []
    for rows in itertools.combinations(range(template.shape[0]), size):
        rows = list(rows)
        poly = np.zeros(exponent.max() + 1)
        for position, k in enumerate(rows):
            minor = np.delete(template[rows][np.arange(size) != position], column, axis=1)
            cofactor = (-1) ** (position + column) * (np.linalg.det(minor) if minor.size else 1.0)
            poly[exponent[k]] += sign_u * coefficient[k] * cofactor
        if np.any(np.abs(poly) > 1e-12 * max(1.0, np.max(np.abs(poly)))):
            polynomials.append(poly)
        if len(polynomials) >= 6:
            break
    return polynomials


def _solve_linear(system, rhs):
    """system y = rhs: the exact solution when consistent and unique, else None and why."""
    solution, _, rank, _ = np.linalg.lstsq(system, rhs, rcond=None)
    scale = max(1.0, np.max(np.abs(rhs)), np.max(np.abs(system @ solution)))
    residual = np.max(np.abs(system @ solution - rhs)) / scale
    if rank < system.shape[1]:
        return None, "the coefficient equations do not fix every unknown (rank deficient)"
    if residual > _RESIDUAL:
        return None, f"the coefficient equations are inconsistent (residual {residual:.2g})"
    return solution, None


def solve(ap: Sequence[float], bp: Sequence[float], ac: Sequence[Coefficient], bc: Sequence[Coefficient],
          gamma: Sequence[float | None], tau: float | None = None) -> SolveResult:
    """Every real solution of A_c A_p + B_c B_p = a_0 u(p) with the assigned ratios (module docstring)."""
    m, c, names = closed_loop_affine(ap, bp, ac, bc)
    degree = m.shape[0] - 1
    if len(gamma) != degree - 1:
        raise InfeasibleDesign(f"the closed loop has degree {degree}, so it has {degree - 1} ratios; "
                               f"gamma lists {len(gamma)}")
    coefficient, exponent, parameter = _target_column(degree, gamma, tau)
    homogeneous = not c.any()  # no fixed coefficient: the scale is free, a0 := 1
    unknowns = names + ([] if homogeneous else ["a0"]) + ([parameter] if parameter else [])
    equations = degree + 1
    excess = equations - len(unknowns)
    kind = "determined" if excess == 0 else ("over-determined" if excess > 0 else "under-determined")
    detail = {
        "determined": "as many coefficient equations as unknowns",
        "over-determined": f"{excess} more equation(s) than unknowns: solutions exist only where they agree",
        "under-determined": f"{-excess} unknown(s) left free" + (": give tau" if parameter == "tau" else ""),
    }[kind]
    # Full order: deg A_c = deg B_c = deg A_p - 1 with every coefficient unknown (A_c may be monic),
    # so that M is the Sylvester matrix of A_p and B_p: the pole-placement case.
    full_order = (len(ac) == len(bc) == len(ap) - 1 and all(isinstance(x, str) for x in bc)
                  and all(isinstance(x, str) for x in ac[1:]))
    structure = Structure(equations, unknowns, kind, detail, bool(full_order))
    if kind == "under-determined":
        raise InfeasibleDesign(f"under-determined: {detail} (unknowns {', '.join(unknowns)}; {equations} equations)")

    candidates: list[float | None]
    if parameter is None:
        candidates = [None]
    else:
        roots: list[float] = []
        for poly in _consistency_polynomials(m, c, coefficient, exponent, homogeneous):
            high_first = np.trim_zeros(poly[::-1], "f")
            r = np.roots(high_first) if high_first.size > 1 else np.array([])
            for x in r[(np.abs(r.imag) <= 1e-8 * np.maximum(1.0, np.abs(r))) & (r.real > 0)].real:
                slope = np.polyder(high_first)
                for _ in range(3):  # Newton polishes the companion-matrix root
                    d = np.polyval(slope, x)
                    x = x - np.polyval(high_first, x) / d if d else x
                roots.append(float(x))
        candidates = sorted(set(round(x, 12) for x in roots))
        if not candidates:
            raise InfeasibleDesign(f"no positive real {parameter} makes the coefficient equations consistent")

    solutions, rejected = [], []
    for p in candidates:
        u = coefficient * (1.0 if p is None else p**exponent)
        system, rhs, _ = _augmented(m, c, u, homogeneous)
        y, why = _solve_linear(system, rhs)
        label = "" if p is None else f"{parameter} = {p:.10g}: "
        if y is None:
            rejected.append(label + why)
            continue
        x = y if homogeneous else y[:-1]
        closed = (m @ x + c)[::-1]
        positive = bool(np.all(closed > 0))
        if not positive:
            rejected.append(label + "gives non-positive closed-loop coefficients, so no ratios exist")
            continue
        bp0 = float(np.asarray(bp, float)[-1])
        solutions.append(Solution(
            parameter=p, tau=time_constant(closed), controller=dict(zip(names, map(float, x))),
            coefficients=tuple(float(v) for v in closed), gamma=tuple(float(g) for g in characteristic_ratios(closed)),
            stable=is_hurwitz(closed), prefilter=float(closed[-1] / bp0) if bp0 != 0 else None, positive=positive,
        ))
    if not solutions:
        raise InfeasibleDesign("no exact solution: " + "; ".join(rejected))
    return SolveResult(structure, tuple(solutions), tuple(rejected))
