"""Locating one sample of a vectorized function on ever finer uniform grids.

Each round samples the bracket in one call of the function (numpy evaluates
65 abscissae about as fast as one) and keeps the two intervals around the
sample that `pick` chooses: a 32-fold narrowing per round, where golden-section
search or bisection need a scalar call per 1.6-fold or 2-fold step (and
scipy.optimize would cost a second of import). The chosen sample stays on the
next grid (its midpoint), so a maximum never decreases from round to round.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

_POINTS = 64  # intervals per round
_RELATIVE_WIDTH = 1e-15  # of the bracket, where rounds stop without a fixed count
_MAX_ROUNDS = 24  # 32^24 = 1e36: any finite bracket of doubles is down to rounding well before


def zoom(
    signal: Callable[[np.ndarray], np.ndarray],
    lo: float,
    hi: float,
    pick: Callable[[np.ndarray, np.ndarray], int],
    rounds: int | None = None,
) -> tuple[float, float]:
    """(t, signal(t)) of the sample pick(s, values) chooses, bracket by bracket, for `rounds` rounds
    or, without a count, until the bracket is 1e-15 of |t| wide (rounding: it stops shrinking)."""
    if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
        raise ValueError(f"zoom needs a finite bracket lo <= hi, got [{lo}, {hi}]")
    done = 0
    while True:
        s = np.linspace(lo, hi, _POINTS + 1)
        v = np.asarray(signal(s))
        i = int(pick(s, v))
        new_lo, new_hi = s[max(i - 1, 0)], s[min(i + 1, _POINTS)]
        done += 1
        narrow = new_hi - new_lo <= _RELATIVE_WIDTH * max(abs(new_hi), abs(new_lo), 1e-300)
        stalled = narrow or (new_lo, new_hi) == (lo, hi) or done >= _MAX_ROUNDS
        if (rounds is not None and done >= rounds) or (rounds is None and stalled):
            return float(s[i]), float(v[i])
        lo, hi = new_lo, new_hi


def zoom_maximum(values_of: Callable[[np.ndarray], np.ndarray], lo: float, hi: float) -> tuple[float, float]:
    """(max, argmax) of a function with one maximum on [lo, hi], to rounding."""
    where, best = zoom(values_of, lo, hi, lambda s, v: int(np.argmax(v)))
    return best, where


def zoom_last_exit(above: Callable[[np.ndarray], np.ndarray], lo: float, hi: float) -> float:
    """Where the boolean `above` (True at lo, False at hi) turns False for the last time in [lo, hi],
    to rounding: the last sample above, bracket by bracket."""

    def last_above(s: np.ndarray, v: np.ndarray) -> int:
        inside = np.flatnonzero(v)
        return int(inside[-1]) if inside.size else 0

    where, _ = zoom(above, lo, hi, last_above)
    return where
