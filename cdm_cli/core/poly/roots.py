"""Roots of a real polynomial, each with a rigorous error bound, listed only where that bound is small.

No floating-point method recovers clustered roots from coefficients: the closed loop
(s + 1)^50 + 0.5 has roots -1 + 0.5^(1/50) e^(j(2m+1)pi/50), real parts -1.984 to -0.0157, and
the companion eigenvalues reach -2.875 on the left. So every root carries a bound:

1. approximations z_i: eigenvalues of the balanced companion matrix (numpy.roots), then
   Aberth-Ehrlich steps on the polynomial itself, whose Horner evaluation is accurate to the
   coefficients' own rounding (|delta p| <= eps sum |a_k| |z|^k), where the eigenvalues are only
   accurate to the largest coefficient;
2. an inclusion by Rouche's theorem on the Taylor expansion p(z_i + h) = sum b_k h^k: where
   |b_1| r > |b_0| + sum_{k>=2} |b_k| r^k, p has exactly one root in |h| <= r, as b_1 h has. The
   b_k come from synthetic division, their rounding is bounded from the same passes on |a|, |z|.
   The smallest such r is the root's bound; the largest tells a real root (its conjugate lies in
   the same disc, so it is the same root). This test is local: the badly placed approximations of
   other, ill-conditioned roots do not spoil it, as they would a Gerschgorin inclusion of all roots.
   Two approximations of one root (overlapping discs) are listed once.

A root is listed only when its bound is below ROOT_TOLERANCE of its modulus and of each non-zero
part, so that the six digits printed are right; a part within the bound of zero is printed as 0.
Otherwise it is None, and the bound says how far the computed value may be off (inf: no disc
isolates it, as for a multiple root). The work is done on the polynomial rescaled by an exact power
of two (s = 2^e sigma), so that the roots of a polynomial in any time unit come out alike and
|z|^n stays in range.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..numerics.arrays import Coefficients
from . import polybatch as pb

ROOT_TOLERANCE = 5e-7  # half a unit in the sixth significant digit
_EPS = np.finfo(float).eps
_ABERTH_STEPS = 60


@dataclass(frozen=True)
class CertifiedRoot:
    value: complex | None  # None: not certain to ROOT_TOLERANCE
    error_bound: float  # |true root - computed root| <= error_bound; inf when no bound holds
    computed: complex  # the floating-point approximation, whatever its accuracy


def _taylor(a: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """b_k = p^(k)(z)/k! at every z (rows), by repeated synthetic division, and bounds on their
    rounding errors plus one rounding of every coefficient (from the same passes on |a| and |z|)."""
    n = a.size - 1
    work = np.broadcast_to(a.astype(complex), (z.size, n + 1)).copy()
    size = np.broadcast_to(np.abs(a), (z.size, n + 1)).copy()
    b = np.zeros((z.size, n + 1), dtype=complex)
    m = np.zeros((z.size, n + 1))
    with np.errstate(all="ignore"):
        for k in range(n + 1):
            for j in range(1, n + 1 - k):
                work[:, j] += work[:, j - 1] * z
                size[:, j] += size[:, j - 1] * np.abs(z)
            b[:, k], m[:, k] = work[:, n - k], size[:, n - k]
    return b, (4 * n + 8) * _EPS * m


def _rouche(a: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(r_min, r_max) per z: p has exactly one root in |s - z| <= r for every r in [r_min, r_max],
    by Rouche against the linear term: |b_1| r > |b_0| + sum_{k>=2} |b_k| r^k on |s - z| = r.
    inf, inf where no radius passes."""
    b, error = _taylor(a, z)
    linear = np.abs(b[:, 1]) - error[:, 1]
    rest = np.abs(b) + error
    r_min, r_max = np.full(z.size, np.inf), np.full(z.size, np.inf)
    with np.errstate(all="ignore"):
        start = rest[:, 0] / linear
        powers = np.arange(b.shape[1])
        for i in range(z.size):
            if not (linear[i] > 0 and np.isfinite(start[i])):
                continue
            passes = []
            for factor in 1.01 * 2.0 ** np.arange(0, 80):
                r = start[i] * factor if start[i] > 0 else np.finfo(float).tiny * factor
                margin = linear[i] * r - rest[i, 0] - np.sum(rest[i, 2:] * r ** powers[2:])
                ok = bool(margin > 1e-12 * linear[i] * r)
                if ok:
                    passes.append(r)
                elif passes:
                    break
            if passes:
                r_min[i], r_max[i] = passes[0], passes[-1]
    return r_min, r_max


def _aberth(a: np.ndarray, z: np.ndarray) -> np.ndarray:
    derivative = np.polyder(a)
    z = z.astype(complex)
    # Distinct starting points: equal eigenvalues would divide by zero.
    spread = 1e-10 * np.maximum(np.abs(z), 1e-300) * np.exp(1j * np.arange(z.size))
    z = np.where(np.array([np.sum(z == x) > 1 for x in z]), z + spread, z)
    for _ in range(_ABERTH_STEPS):
        with np.errstate(all="ignore"):
            ratio = np.polyval(a, z) / np.polyval(derivative, z)
            gaps = z[:, None] - z[None, :]
            np.fill_diagonal(gaps, np.inf)
            step = ratio / (1 - ratio * np.sum(1.0 / gaps, axis=1))
        step = np.where(np.isfinite(step), step, 0)
        z = z - step
        if np.all(np.abs(step) <= 4 * _EPS * np.abs(z)):
            break
    return z


def _listed(z: complex, bound: float) -> complex | None:
    if not bound <= ROOT_TOLERANCE * abs(z):
        return None
    parts = []
    for part in (z.real, z.imag):
        if abs(part) <= bound:
            parts.append(0.0)  # zero to within the bound
        elif bound <= ROOT_TOLERANCE * abs(part):
            parts.append(part)
        else:
            return None
    return complex(*parts)


def certified_roots(coefficients_high_first: Coefficients) -> tuple[CertifiedRoot, ...]:
    """Every root of the real polynomial (highest power first), sorted by real then imaginary part
    of the computed value, with its bound; value None where the bound exceeds ROOT_TOLERANCE."""
    c = np.trim_zeros(np.asarray(coefficients_high_first, dtype=np.float64), "f")
    if c.size == 0 or not np.all(np.isfinite(c)):
        raise ValueError("the polynomial must have finite coefficients, not all zero")
    zeros = c.size - np.trim_zeros(c, "b").size  # exact roots at s = 0
    c = np.trim_zeros(c, "b")
    out = [CertifiedRoot(0j, 0.0, 0j)] * zeros
    if c.size > 1:
        ascending = c[::-1][None, :]
        _, scaled, exponents, _ = pb.power_of_two_balance(ascending, ascending)
        e = int(exponents[0])
        a = scaled[0, ::-1]
        z = _aberth(a, np.roots(a))
        r_min, r_max = _rouche(a, z)
        # Two approximations of one root: their discs overlap; only the first is kept.
        for i in range(z.size):
            for j in range(i):
                if np.isfinite(r_min[j]) and abs(z[i] - z[j]) <= r_min[i] + r_max[j]:
                    r_min[i] = np.inf
        for i, value in enumerate(z):
            real = np.isfinite(r_min[i]) and r_min[i] + 2 * abs(value.imag) <= r_max[i]
            # Exactly one root within r_max, and its conjugate is a root there too: it is real.
            value = complex(value.real, 0.0) if real else complex(value)
            value = complex(np.ldexp(value.real, e), np.ldexp(value.imag, e))
            bound = float(np.ldexp(r_min[i], e))
            out.append(CertifiedRoot(_listed(value, bound), bound, value))
    return tuple(sorted(out, key=lambda r: (r.computed.real, r.computed.imag)))


def uncertain_note(roots: Sequence[CertifiedRoot]) -> str | None:
    """Why some roots are not listed, or None when all are."""
    missing = [r for r in roots if r.value is None]
    if not missing:
        return None
    unbounded = sum(not np.isfinite(r.error_bound) for r in missing)
    bounds = [r.error_bound for r in missing if np.isfinite(r.error_bound)]
    detail = "; ".join(
        ([f"error bounds up to {max(bounds):.3g}"] if bounds else [])
        + ([f"{unbounded} not isolated by any bound"] if unbounded else [])
    )
    return (
        f"{len(missing)} of {len(roots)} roots are not listed: computed from the coefficients in floating "
        f"point they are not certain to {ROOT_TOLERANCE:g} relative ({detail}); clustered and high-order "
        "roots are ill-conditioned. Stability is decided by the exact Routh test, not by them"
    )
