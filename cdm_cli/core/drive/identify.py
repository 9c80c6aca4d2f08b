"""The damped two-mass drive identified from a measured frequency response.

The measurement is motor speed over torque command, G(jw) in rad/s per N m.
The model is DrivePlant.frequency_response (core/drive/as_built.py) with bl = 0:
    G(s) = (Jl s^2 + cs s + Ks) / (s (Jm Jl s^2 + cs J s + Ks J)),  J = Jm + Jl,
times 1/(T s + 1) for the torque lag and e^{-s Td} for the measurement delay.

The fit starts from features of |G| w, which is 1/J below the notch, 1/Jm far
above the peak, has its notch at w_a = sqrt(Ks/Jl) and its peak at
w_r = sqrt(Ks J/(Jm Jl)) (eq. 10), and half-power peak width 2 zeta_r w_r =
cs J/(Jm Jl). It then minimizes the complex log of G_model/G_measured: the real
part is the log-magnitude error (nepers), the imaginary part the phase error
(rad), taken on the principal branch so that a wrapped or offset measured phase
changes nothing. Parameters are fitted as logarithms, which keeps them positive
and makes the result independent of the units.

The 1-sigma errors come from the Jacobian J at the solution scaled by the
residual variance, cov = s^2 (J^T J)^-1 with s^2 = |r|^2/(2N - p): the
standard (Gauss-Newton) covariance, exact for small independent complex
log-normal noise. Residuals correlated along frequency (a model that misses
part of the drive, or smoothed measurement noise) widen it by (1 + rho)/(1 - rho).
A parameter whose relative error exceeds MAX_RELATIVE_SIGMA is not determined
by the data, and the fit refuses it rather than print it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np

from ...errors import InfeasibleDesign, SpecError
from .as_built import DrivePlant

PARAMETERS = ("Jm", "Jl", "Ks", "cs", "torque_lag_s", "delay_s")
UNITS = {
    "Jm": "kg m^2",
    "Jl": "kg m^2",
    "Ks": "N m/rad",
    "cs": "N m s/rad",
    "torque_lag_s": "s",
    "delay_s": "s",
    "omega_a": "rad/s",
    "omega_r": "rad/s",
    "q": "",
}
MIN_POINTS = 20
# Above 50 % at 1 sigma the data cannot tell the value from half or twice it.
MAX_RELATIVE_SIGMA = 0.5
# Residuals this correlated along frequency are a pattern the model misses, not noise.
SYSTEMATIC_CORRELATION = 0.5
# Beyond these the model does not describe the measurement; `cdm identify` exits 1.
FIT_LIMIT_DB, FIT_LIMIT_DEG = 2.0, 13.0  # the same noise level: 0.23 neper, 0.23 rad
# A local misfit: the residual averaged over LOCAL_WINDOW neighbouring points (noise at the rms limit
# averages to a third of it there), beyond three times the rms limits.
LOCAL_WINDOW = 9
LOCAL_LIMIT_DB, LOCAL_LIMIT_DEG = 3 * FIT_LIMIT_DB, 3 * FIT_LIMIT_DEG
# A start for a lag or delay the data show no sign of: small against the band.
_SMALL_TIME = 0.05
# Log-parameters are held within e^±25 of the start: a vanishing one stops there, unresolved.
_LOG_RANGE = 25.0


class BadMeasurement(SpecError):
    """The response cannot be a measurement of the drive as given (exit 2)."""


class UndeterminedParameter(InfeasibleDesign):
    """The measurement does not determine a parameter of the model (exit 3)."""


@dataclass(frozen=True)
class Features:
    """Starting values read off |G| w: the notch, the peak, the asymptotes and the peak width."""

    omega_a: float
    omega_r: float
    Jm: float
    Jl: float
    Ks: float
    cs: float
    torque_lag_s: float
    delay_s: float


@dataclass(frozen=True)
class DriveFit:
    """The identified drive and how well the data determine it.

    `relative_sigma` holds the 1-sigma relative standard error of every fitted
    parameter and of the derived omega_a, omega_r and q; fixed parameters are
    absent from it. `covariance` is that of the logarithms of `fitted`, in order.
    """

    plant: DrivePlant
    fitted: tuple[str, ...]
    fixed: Mapping[str, float]
    with_lag: bool
    with_delay: bool
    relative_sigma: Mapping[str, float]
    covariance: np.ndarray = field(repr=False)
    points: int
    rms_error_db: float
    rms_error_deg: float
    residual_correlation: float  # lag-1, along frequency
    sigma_inflation: float  # factor on the 1-sigma errors for that correlation, >= 1
    start: Features
    evaluations: int  # of the model, the Jacobians' included
    local_error_db: float = 0.0  # the worst local misfit: |residual| averaged over LOCAL_WINDOW points
    local_error_deg: float = 0.0
    local_error_frequency_rad_s: float = 0.0  # where the worst local misfit (in dB or deg) lies
    band_rad_s: tuple[float, float] = (0.0, 0.0)  # the measured frequencies' range

    @property
    def describes_data(self) -> bool:
        """The rms misfit within FIT_LIMIT_DB and FIT_LIMIT_DEG, and no local misfit beyond
        LOCAL_LIMIT_DB or LOCAL_LIMIT_DEG (a resonance the model lacks hides under a small rms)."""
        return (
            self.rms_error_db <= FIT_LIMIT_DB
            and self.rms_error_deg <= FIT_LIMIT_DEG
            and self.local_error_db <= LOCAL_LIMIT_DB
            and self.local_error_deg <= LOCAL_LIMIT_DEG
        )

    @property
    def omega_a(self) -> float:
        return math.sqrt(self.plant.Ks / self.plant.Jl)

    @property
    def omega_r(self) -> float:
        p = self.plant
        return math.sqrt(p.Ks * (p.Jm + p.Jl) / (p.Jm * p.Jl))

    @property
    def q(self) -> float:
        return self.plant.Jm / (self.plant.Jm + self.plant.Jl)

    def value(self, name: str) -> float:
        """A parameter (PARAMETERS) or a derived quantity (omega_a, omega_r, q)."""
        value: float = getattr(self, name) if name in ("omega_a", "omega_r", "q") else getattr(self.plant, name)
        return value


def _plant(values: Mapping[str, float]) -> DrivePlant:
    return DrivePlant(
        Jm=values["Jm"],
        Jl=values["Jl"],
        Ks=values["Ks"],
        cs=values["cs"],
        torque_lag_s=values["torque_lag_s"],
        delay_s=values["delay_s"],
    )


def check_measurement(omega: np.ndarray, response: np.ndarray) -> None:
    """The array checks the CSV reader makes with row numbers, for callers that pass arrays."""
    if omega.ndim != 1 or omega.shape != response.shape:
        raise BadMeasurement("the frequencies and the response must be 1-D arrays of one length")
    if len(omega) < MIN_POINTS:
        raise BadMeasurement(f"{len(omega)} points: identification needs at least {MIN_POINTS}")
    if not (np.all(np.isfinite(omega)) and np.all(np.isfinite(response))):
        raise BadMeasurement("the frequencies and the response must be finite")
    if omega[0] <= 0 or np.any(np.diff(omega) <= 0):
        raise BadMeasurement("the frequencies must be positive and strictly increasing")
    if np.any(response == 0):
        raise BadMeasurement("the response must be non-zero at every frequency (its logarithm is fitted)")


def _vertex(x: np.ndarray, y: np.ndarray, i: int) -> float:
    """Abscissa of the parabola through three points around index i (the extremum between samples)."""
    if i == 0 or i == len(x) - 1:
        return float(x[i])
    x0, x1, x2 = x[i - 1 : i + 2]
    y0, y1, y2 = y[i - 1 : i + 2]
    denominator = (x0 - x1) * (x0 - x2) * (x1 - x2)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / denominator
    b = (x2**2 * (y0 - y1) + x1**2 * (y2 - y0) + x0**2 * (y1 - y2)) / denominator
    return float(np.clip(-b / (2 * a), x0, x2)) if a != 0 else float(x1)


def _crossing(log_w: np.ndarray, level: np.ndarray, start: int, step: int, threshold: float) -> float | None:
    """log w where `level` first falls below `threshold` walking from `start` by `step`, interpolated."""
    i = start
    while 0 <= i + step < len(level):
        if level[i + step] < threshold:
            t = (level[i] - threshold) / (level[i] - level[i + step])
            return float(log_w[i] + t * (log_w[i + step] - log_w[i]))
        i += step
    return None


def features(
    omega: np.ndarray,
    response: np.ndarray,
    fixed: Mapping[str, float] | None = None,
    with_lag: bool = False,
    with_delay: bool = False,
) -> Features:
    """Starting values from the shape of |G| w (module docstring); refuses a band without notch or peak."""
    fixed = fixed or {}
    log_w = np.log(omega)
    inertia = np.log(np.abs(response) * omega)  # log(1/J_effective)
    band = f"{omega[0]:.4g}-{omega[-1]:.4g} rad/s"
    peak = int(np.argmax(inertia))
    if peak == len(omega) - 1 or peak == 0:
        raise UndeterminedParameter(
            f"no resonance peak of |G| w inside the measured band {band}: the sweep must extend "
            "above the resonance w_r to determine Jm, Jl and Ks (or the shaft damps the resonance "
            "out, and the drive acts as one inertia)"
        )
    notch = int(np.argmin(inertia[:peak]))
    if notch == 0:
        raise UndeterminedParameter(
            f"no anti-resonance (notch of |G| w) below the resonance inside the measured band {band}: "
            "Jl and Ks cannot be determined; the sweep must start below the notch w_a"
        )
    omega_a = math.exp(_vertex(log_w, inertia, notch))
    omega_r = math.exp(_vertex(log_w, inertia, peak))
    if not omega_a < omega_r:
        raise UndeterminedParameter(f"the notch ({omega_a:.4g} rad/s) is not below the peak ({omega_r:.4g} rad/s)")

    below = omega < omega_a / 2
    # Far below the notch G = 1/(j w J): j G is positive real. A negative one is a sign slip.
    if np.count_nonzero(below) >= 3 and np.mean((1j * response[below] / np.abs(response[below])).real) < 0:
        raise BadMeasurement(
            "the phase below the notch is near +90 deg, not -90 deg: the response looks inverted; "
            "it must be motor speed over torque command, with speed and torque of one sign convention"
        )

    # |G| w = h(w)/Jm for the undamped model without lag, h = |w_a^2 - w^2| / |w_r^2 - w^2|.
    # Below the notch h -> q and |G| w -> 1/J, above the peak h -> 1 and |G| w -> 1/Jm:
    # both asymptotes give Jm = h/(|G| w), and so does every point between, undamped.
    h = np.abs(omega_a**2 - omega**2) / np.abs(omega_r**2 - omega**2)
    away = (np.abs(log_w - math.log(omega_a)) > 0.2) & (np.abs(log_w - math.log(omega_r)) > 0.2)
    away &= omega < 4 * omega_r  # a torque lag bends the top of the band
    ratios = h[away] / np.exp(inertia[away]) if np.any(away) else h / np.exp(inertia)
    q = (omega_a / omega_r) ** 2
    if "Jm" in fixed:
        Jm = fixed["Jm"]
    elif "Jl" in fixed:
        Jm = fixed["Jl"] * q / (1 - q)
    elif "Ks" in fixed:
        Jm = fixed["Ks"] / omega_a**2 * q / (1 - q)
    else:
        Jm = float(np.median(ratios))
    Jl = fixed.get("Jl", Jm * (1 / q - 1))
    Ks = fixed.get("Ks", Jl * omega_a**2)

    # Half-power width of the peak: cs J/(Jm Jl) = 2 zeta_r w_r = delta w.
    threshold = inertia[peak] - 0.5 * math.log(2.0)
    left = _crossing(log_w, inertia, peak, -1, threshold)
    right = _crossing(log_w, inertia, peak, +1, threshold)
    sides = [abs(x - math.log(omega_r)) for x in (left, right) if x is not None]
    width = omega_r * 2 * (math.exp(sum(sides) / len(sides)) - 1) if sides else 0.2 * omega_r
    seen_damping = width * Jm * Jl / (Jm + Jl)
    cs = fixed.get("cs", seen_damping)

    torque_lag, delay = fixed.get("torque_lag_s", 0.0), fixed.get("delay_s", 0.0)
    # The damping the data show, even when cs is fixed: the ratio stays smooth through the features.
    mechanics = DrivePlant(Jm, Jl, Ks, cs=seen_damping).frequency_response(omega)
    ratio = response / mechanics
    top = omega > 2 * omega_r
    if not np.any(top):
        top = omega >= omega[len(omega) * 3 // 4]
    if with_lag and "torque_lag_s" not in fixed:
        # |1/(jwT + 1)|^-2 - 1 = w^2 T^2 on the top of the band, fitted through the origin.
        rho = np.abs(ratio[top]) * np.median(1 / np.abs(ratio[~top])) if np.any(~top) else np.abs(ratio[top])
        square = float(np.sum((rho**-2 - 1) * omega[top] ** 2) / np.sum(omega[top] ** 4))
        torque_lag = math.sqrt(square) if square > 0 else _SMALL_TIME / omega[-1]
    if with_delay and "delay_s" not in fixed:
        # The phase left after the mechanics and the lag falls as -w Td. Its slope, not its level,
        # gives Td: a whole turn lost while unwrapping through the features shifts only the level.
        phase = np.unwrap(np.angle(ratio)) + np.arctan(omega * torque_lag)
        slope = np.polyfit(omega[top], phase[top], 1)[0] if np.count_nonzero(top) > 2 else 0.0
        delay = float(-slope) if slope < 0 else _SMALL_TIME / omega[-1]
    return Features(omega_a, omega_r, Jm, Jl, Ks, cs, torque_lag, delay)


def residual_correlation(residual: np.ndarray) -> float:
    """Lag-1 autocorrelation of the residuals along frequency, real and imaginary parts pooled."""
    n = len(residual) // 2
    parts = (residual[:n], residual[n:])
    energy = sum(float(p @ p) for p in parts)
    return sum(float(p[:-1] @ p[1:]) for p in parts) / energy if energy > 0 else 0.0


def central_jacobian(function: Callable[[np.ndarray], np.ndarray], x: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """d function/dx by central differences: O(step^2) error, about 1e-12 here in log parameters."""
    columns = []
    for i in range(len(x)):
        dx = np.zeros_like(x)
        dx[i] = step
        columns.append((function(x + dx) - function(x - dx)) / (2 * step))
    return np.column_stack(columns)


def _covariance(jacobian: np.ndarray, residual: np.ndarray, inflation: float) -> np.ndarray:
    """inflation s^2 (J^T J)^-1; a direction the data do not see gets infinite variance.

    J^T J is p x p with p <= 6, formed and inverted without the threaded BLAS, which on a busy
    machine costs more than the whole fit. The columns are scaled to unit length first, so an
    eigenvalue below 1e-14 means a genuinely blind direction (singular ratio 1e-7), not units.
    """
    dof = max(jacobian.shape[0] - jacobian.shape[1], 1)
    variance = inflation * float(residual @ residual) / dof
    scale = np.sqrt(np.einsum("ki,ki->i", jacobian, jacobian))
    if not np.all(scale > 0):
        cov = np.full((jacobian.shape[1],) * 2, np.inf)
        seen = scale > 0
        if np.any(seen):
            cov[np.ix_(seen, seen)] = _covariance(jacobian[:, seen], residual, inflation) / variance
        partial: np.ndarray = variance * cov
        return partial
    unit = jacobian / scale
    eigenvalues, vectors = np.linalg.eigh(np.einsum("ki,kj->ij", unit, unit))
    keep = eigenvalues > 1e-14 * eigenvalues[-1]
    inverse = np.where(keep, 1.0 / np.where(keep, eigenvalues, 1.0), np.inf)
    with np.errstate(invalid="ignore"):
        cov = (vectors * inverse) @ vectors.T
    # 0 * inf is NaN where a parameter has no share in a blind direction: it is still unknown.
    cov[~np.isfinite(cov)] = np.inf
    if not np.all(keep):
        touched = np.any(np.abs(vectors[:, ~keep]) > 1e-9, axis=1)
        cov[np.ix_(touched, touched)] = np.inf
    covariance: np.ndarray = variance * cov / np.outer(scale, scale)
    return covariance


def _derived_gradients(values: Mapping[str, float]) -> dict[str, dict[str, float]]:
    """d log(derived)/d log(parameter), from (10) and (12)."""
    J = values["Jm"] + values["Jl"]
    shares = {"Jm": values["Jm"] / J, "Jl": values["Jl"] / J}
    return {
        "omega_a": {"Ks": 0.5, "Jl": -0.5},
        "omega_r": {"Ks": 0.5, "Jm": 0.5 * (shares["Jm"] - 1), "Jl": 0.5 * (shares["Jl"] - 1)},
        "q": {"Jm": 1 - shares["Jm"], "Jl": -shares["Jl"]},
    }


def _checked_fixed(fixed: Mapping[str, float] | None) -> dict[str, float]:
    """The held parameters, each a model parameter with a finite value (positive Jm, Jl, Ks)."""
    fixed = dict(fixed or {})
    for name, value in fixed.items():
        if name not in PARAMETERS:
            raise SpecError(f"--fix {name}: not a model parameter; choose from {', '.join(PARAMETERS)}")
        floor_ok = value > 0 if name in ("Jm", "Jl", "Ks") else value >= 0
        if not (floor_ok and math.isfinite(value)):
            raise SpecError(
                f"--fix {name}={value}: must be {'positive' if name in ('Jm', 'Jl', 'Ks') else 'non-negative'} and finite"
            )
    return fixed


def _relative_sigma(values: dict[str, float], fitted: tuple[str, ...], covariance: np.ndarray) -> dict[str, float]:
    """The relative 1-sigma error of each fitted parameter (the fit is in log space), and of the
    derived ones by the first-order propagation of the covariance."""
    sigma = {name: float(math.sqrt(covariance[i, i])) for i, name in enumerate(fitted)}
    for derived, gradient in _derived_gradients(values).items():
        g = np.array([gradient.get(name, 0.0) for name in fitted])
        used = g != 0
        sigma[derived] = float(math.sqrt(g[used] @ covariance[np.ix_(used, used)] @ g[used])) if np.any(used) else 0.0
    return sigma


def fit_drive(
    omega: Sequence[float] | np.ndarray,
    response: Sequence[complex] | np.ndarray,
    with_lag: bool = False,
    with_delay: bool = False,
    fixed: Mapping[str, float] | None = None,
) -> DriveFit:
    """Identify the damped two-mass drive from its frequency response.

    Parameters
    ----------
    omega : increasing positive frequencies, rad/s.
    response : complex motor speed over torque command at omega, rad/s per N m.
    with_lag, with_delay : also fit the torque lag 1/(T s + 1) and the delay e^{-s Td}.
    fixed : parameters held at known values (e.g. Jm from the datasheet); fixing
        torque_lag_s or delay_s includes that part of the model at the value given.

    Raises UndeterminedParameter (exit 3) when the band lacks the notch or the
    peak, or a fitted parameter's relative 1-sigma error exceeds MAX_RELATIVE_SIGMA.
    """
    from scipy.optimize import least_squares

    omega = np.asarray(omega, dtype=float)
    response = np.asarray(response, dtype=complex)
    check_measurement(omega, response)
    fixed = _checked_fixed(fixed)
    with_lag = with_lag or "torque_lag_s" in fixed
    with_delay = with_delay or "delay_s" in fixed
    optional = tuple(n for n, on in (("torque_lag_s", with_lag), ("delay_s", with_delay)) if on)
    fitted = tuple(n for n in PARAMETERS[:4] + optional if n not in fixed)
    if not fitted:
        raise SpecError("every parameter is fixed: nothing is left to identify")
    start = features(omega, response, fixed, with_lag, with_delay)
    base = {n: getattr(start, n) for n in PARAMETERS}
    base.update(fixed)
    for name in PARAMETERS[4:]:
        if name not in optional:
            base[name] = 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        x0 = np.log([base[n] for n in fitted])
    if not np.all(np.isfinite(x0)):  # e.g. --fix Jm=1e308: the rest of the start overflows
        held = ", ".join(f"{k}={v:g}" for k, v in fixed.items())
        bad = ", ".join(f"{n} = {base[n]:g}" for n, v in zip(fitted, x0) if not np.isfinite(v))
        check = "the fixed values and their units (kg m^2, N m/rad, s)" if fixed else "the units of the measurement"
        raise InfeasibleDesign(
            f"the starting values read from the measurement (from {omega[0]:.3g} to "
            f"{omega[-1]:.3g} rad/s){' with ' + held + ' fixed' if fixed else ''} leave "
            f"floating point ({bad}): check {check}"
        )

    def model(x: np.ndarray) -> np.ndarray:
        values = dict(base)
        values.update(zip(fitted, np.exp(x)))
        return _plant(values).frequency_response(omega)

    calls = [0]

    def residuals(x: np.ndarray) -> np.ndarray:
        calls[0] += 1
        error = np.log(model(x) / response)  # principal branch: phase error in (-pi, pi]
        return np.concatenate([error.real, error.imag])

    # Levenberg-Marquardt (MINPACK) needs no dense SVD per step, unlike the bounded methods.
    solution = least_squares(residuals, x0, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    x = np.clip(solution.x, x0 - _LOG_RANGE, x0 + _LOG_RANGE)  # a vanishing parameter, held finite
    values = dict(base)
    values.update(zip(fitted, np.exp(x)))
    residual = residuals(x)
    n = len(omega)
    correlation = residual_correlation(residual)
    # Residuals correlated along frequency carry fewer independent errors than points: an AR(1)
    # sequence with lag-1 correlation rho has N (1 - rho)/(1 + rho) of them. A model that misses
    # part of the drive leaves such residuals, and its errors widen to say so.
    rho = min(max(correlation, 0.0), 0.99)
    inflation = (1 + rho) / (1 - rho)
    covariance = _covariance(central_jacobian(residuals, x), residual, inflation)
    sigma = _relative_sigma(values, fitted, covariance)
    plant = _plant(values)
    result = DriveFit(
        plant=plant,
        fitted=fitted,
        fixed=dict((k, v) for k, v in fixed.items()),
        with_lag=with_lag,
        with_delay=with_delay,
        relative_sigma=sigma,
        covariance=covariance,
        points=n,
        rms_error_db=float(20 / math.log(10) * math.sqrt(np.mean(residual[:n] ** 2))),
        rms_error_deg=float(math.degrees(math.sqrt(np.mean(residual[n:] ** 2)))),
        residual_correlation=correlation,
        sigma_inflation=math.sqrt(inflation),
        start=start,
        evaluations=calls[0],
        **_local_misfit(omega, residual[:n], residual[n:]),
    )
    _refuse_undetermined(result, omega)
    return result


class _LocalMisfit(TypedDict):
    """The local-misfit fields of DriveFit."""

    local_error_db: float
    local_error_deg: float
    local_error_frequency_rad_s: float
    band_rad_s: tuple[float, float]


def _local_misfit(omega: np.ndarray, log_magnitude: np.ndarray, phase: np.ndarray) -> _LocalMisfit:
    """The largest running mean of |residual| over LOCAL_WINDOW points, in dB and deg, and where the
    larger of the two (relative to its limit) lies."""
    window = min(LOCAL_WINDOW, len(omega))
    kernel = np.ones(window) / window
    db = np.convolve(np.abs(log_magnitude), kernel, mode="valid") * 20 / math.log(10)
    deg = np.degrees(np.convolve(np.abs(phase), kernel, mode="valid"))
    worst = int(np.argmax(np.maximum(db / LOCAL_LIMIT_DB, deg / LOCAL_LIMIT_DEG)))
    return {
        "local_error_db": float(np.max(db)),
        "local_error_deg": float(np.max(deg)),
        "local_error_frequency_rad_s": float(omega[worst + window // 2]),
        "band_rad_s": (float(omega[0]), float(omega[-1])),
    }


def local_misfit_note(fit: DriveFit) -> str | None:
    """The worst local misfit, when it is beyond its limits: a mode the model lacks."""
    if fit.local_error_db <= LOCAL_LIMIT_DB and fit.local_error_deg <= LOCAL_LIMIT_DEG:
        return None
    missing = " or ".join(o for o, on in (("--with-lag", not fit.with_lag), ("--with-delay", not fit.with_delay)) if on)
    low, high = math.log(fit.band_rad_s[0]), math.log(fit.band_rad_s[1])
    at_top = high > low and (math.log(fit.local_error_frequency_rad_s) - low) / (high - low) > 0.9
    cause = (
        f"a phase lag growing to the top of the band, as a torque lag or a delay the model lacks gives: try {missing}"
        if at_top and missing
        else "a mode the two-mass model lacks, such as a second resonance"
    )
    return (
        f"the model misses the measurement locally by {fit.local_error_db:.3g} dB and {fit.local_error_deg:.3g} "
        f"deg near {fit.local_error_frequency_rad_s / (2 * math.pi):.4g} Hz (limits {LOCAL_LIMIT_DB:g} dB, "
        f"{LOCAL_LIMIT_DEG:g} deg over {LOCAL_WINDOW} points): {cause}"
    )


def systematic_note(fit: DriveFit) -> str:
    """Why errors were widened: residuals that follow a pattern rather than noise."""
    missing = " or ".join(o for o, on in (("--with-lag", not fit.with_lag), ("--with-delay", not fit.with_delay)) if on)
    return (
        f"the residuals are systematic (lag-1 correlation {fit.residual_correlation:.2f}, 1-sigma errors "
        f"widened x{fit.sigma_inflation:.3g}): the model misses part of the measurement"
        + (f"; try {missing}" if missing else "")
    )


_HINTS = {
    "torque_lag_s": "the measurement shows no torque lag within its band; drop --with-lag or give it with --fix torque_lag_s=VALUE",
    "delay_s": "the measurement shows no delay within its band; drop --with-delay or give it with --fix delay_s=VALUE",
    "cs": "the shaft damping is below what the data resolve; hold it with --fix cs=VALUE (0 for none)",
}


def _refuse_undetermined(fit: DriveFit, omega: np.ndarray) -> None:
    loose = [n for n in fit.fitted if not fit.relative_sigma[n] <= MAX_RELATIVE_SIGMA]
    if not loose:
        return
    # The model's own misfit first, when there is one: a missing mode, lag or delay is the cause,
    # and the loose parameters follow from it (a wider sweep would not help).
    causes = [
        note
        for note in (
            local_misfit_note(fit),
            systematic_note(fit) if fit.residual_correlation > SYSTEMATIC_CORRELATION else None,
        )
        if note
    ]
    lines = list(causes)
    for name in loose:
        error = fit.relative_sigma[name]
        size = "unbounded" if not math.isfinite(error) else f"{100 * error:.3g} %"
        hint = _HINTS.get(
            name,
            f"the band {omega[0]:.4g}-{omega[-1]:.4g} rad/s does not pin it down; "
            + ("hold it" if causes else "widen the sweep or hold it")
            + f" with --fix {name}=VALUE",
        )
        lines.append(f"{name} is not determined by the data (1-sigma relative error {size}): {hint}")
    raise UndeterminedParameter("\n".join(lines))


@dataclass(frozen=True)
class FitCurves:
    """Measured and fitted response on the measured frequencies, and the residuals (model - data)."""

    omega: np.ndarray
    measured: np.ndarray
    model: np.ndarray
    residual_db: np.ndarray
    residual_deg: np.ndarray


def fit_curves(
    fit: DriveFit, omega: Sequence[float] | np.ndarray, response: Sequence[complex] | np.ndarray
) -> FitCurves:
    """The curves behind a Bode comparison of `fit` with the measurement it came from."""
    omega = np.asarray(omega, dtype=float)
    response = np.asarray(response, dtype=complex)
    model = fit.plant.frequency_response(omega)
    error = np.log(model / response)
    return FitCurves(omega, response, model, 20 / math.log(10) * error.real, np.degrees(error.imag))
