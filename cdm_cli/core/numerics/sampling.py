"""Sampling a continuous transfer function: the zero-order hold and Tustin's rule, in z and in w.

A sampled loop is analysed in w, z = (1 + w)/(1 - w) (margins.bilinear): the unit circle is the
imaginary w axis, its inside the left half plane. The zero-order hold of a realization (A, B, C, D)
is x[k+1] = Phi x[k] + Gamma u[k], Phi = e^{A T}, Gamma = int_0^T e^{A t} dt B (`zoh`); in w it is
taken straight from the state space (`zoh_in_w`), never from the z-domain polynomials, whose roots
crowd at z = 1 at a fast sample time. Tustin's rule s = (2/T)(z - 1)/(z + 1) is s = (2/T) w, exact
in w (`tustin_in_w`).
"""

from __future__ import annotations

import numpy as np

from .arrays import Coefficients, FloatArray
from .linalg import expm

StateSpace = tuple[FloatArray, FloatArray, FloatArray, FloatArray]


def zoh(a: FloatArray, b: FloatArray, sample_time: float) -> tuple[FloatArray, FloatArray]:
    """Phi = e^{A T} and Gamma = int_0^T e^{A s} ds B from one exponential of [[A, B], [0, 0]] T."""
    n, m = a.shape[0], b.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    exponential = expm(block * sample_time)
    return exponential[:n, :n], exponential[:n, n:]


def controllable_realization(num: Coefficients, den: Coefficients) -> StateSpace:
    """Controller canonical (A, B, C, D) of a proper num/den, as scipy.signal.tf2ss builds it."""
    numerator = np.atleast_1d(np.asarray(num, dtype=np.float64))
    denominator = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=np.float64)), "f")
    numerator = np.concatenate((np.zeros(max(denominator.size - numerator.size, 0)), numerator))[-denominator.size :]
    numerator, denominator = numerator / denominator[0], denominator / denominator[0]
    n = denominator.size - 1
    d = np.array([[numerator[0]]])
    a = np.zeros((n, n))
    a[0, :] = -denominator[1:]
    a[1:, :-1] = np.eye(n - 1)
    b = np.zeros((n, 1))
    b[0, 0] = 1.0
    c = (numerator[1:] - numerator[0] * denominator[1:])[None, :]
    return a, b, c, d


def zoh_in_w(
    a: FloatArray, b: FloatArray, c: FloatArray, d: float, sample_time: float
) -> tuple[FloatArray, FloatArray]:
    """The zero-order-hold discretization of (a, b, c, d) as polynomials in w, z = (1 + w)/(1 - w).

    zI - Phi = ((I - Phi) + w (I + Phi)) / (1 - w), so G(z) = (1 - w) c (wI - A_w)^-1 B_w + d with
    A_w = (I + Phi)^-1 (Phi - I) and B_w = (I + Phi)^-1 Gamma. Phi - I = a Psi, Psi = int_0^T e^(a t) dt,
    is taken from one matrix exponential: forming e^(aT) - I would cancel all digits of a fast
    sample time, and so would the z-domain polynomials (their roots crowd at z = 1).
    """
    n = a.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n], block[:n, n:] = a * sample_time, np.eye(n) * sample_time
    psi = expm(block)[:n, n:]
    change = a @ psi
    middle = 2.0 * np.eye(n) + change
    a_w, b_w = np.linalg.solve(middle, change), np.linalg.solve(middle, psi @ b)
    # c (wI - A)^-1 b = (det(wI - A + b c) - det(wI - A)) / det(wI - A), as scipy.signal.ss2tf forms it
    den: FloatArray = np.asarray(np.poly(a_w), dtype=np.float64)
    num: FloatArray = np.poly(a_w - np.outer(b_w, c)) - den
    numerator: FloatArray = np.polyadd(np.polymul([-1.0, 1.0], num), d * den)
    return numerator, den


def tustin_in_w(num: Coefficients, den: Coefficients, sample_time: float) -> tuple[FloatArray, FloatArray]:
    """num/den (highest power first) under Tustin's rule, in w: s = (2/T) w, so the coefficient of
    s^k is multiplied by (2/T)^k."""

    def scaled(p: Coefficients) -> FloatArray:
        q = np.asarray(p, dtype=np.float64)
        out: FloatArray = (q * (2.0 / sample_time) ** np.arange(q.size - 1, -1, -1)).astype(np.float64)
        return out

    return scaled(num), scaled(den)
