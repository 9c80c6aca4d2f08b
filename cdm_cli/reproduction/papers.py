"""The two papers, reproduced: every computed figure, and every number they print, compared.

`reproduction(paper)` returns the figure plans (computed lazily, one at a time,
so that progress can be shown) and the entries of numbers.json. The numerics
all come from cdm_cli.core; this module only chooses the cases the papers show
and compares. Nothing here draws (plots/reproduction.py) or writes (cli/reproduce.py).

How `agrees` is decided is stated in RULES (and written into numbers.json).
`known_discrepancy` marks the entries where the paper itself is wrong or imprecise
(the misprints listed with the papers, and those found here); the note says why.
Any other disagreement is a regression.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from decimal import Decimal
from functools import cached_property
from typing import Any

import numpy as np

from ..errors import VerificationError

PAPERS = ("paper000", "paper001")
TITLES = {
    "paper000": "Control of Transient Response via Polynomial Method",
    "paper001": "Controller Design for Time Domain Specifications",
}
SETTLING_BAND_PCT = 2.0
DEGENERATE_PHASE_MARGIN_DEG = 1.0
FORMULA_TOLERANCE = 1e-9
IDENTITY_TOLERANCE = 1e-12

RULES = {
    "rounded": "the printed decimal is the computed value rounded: |computed - printed| <= half a unit "
    "of the last printed digit (1.0962: 0.00005)",
    "approximate": "the paper says close to or approximately: |computed - printed| <= one unit of the "
    "last printed digit (2.5: 0.1; 5: 1)",
    "exact": "an integer or a fraction (rank 4, q >= 1/4): equal to 1e-12 relative",
    "formula": "a printed expression or equation, evaluated at the stated point, equals the computed value "
    "to 1e-9 relative; an expression naming an undefined symbol cannot agree",
    "identity": "a printed = 0: the residual is at most 1e-12 of the size of its terms",
    "bound": "a printed inequality (< 1 %) holds",
    "nearly zero": "an overshoot within the 2 % settling band; a phase margin under 1 deg (below that "
    "a design counts as degenerate)",
    "claim": "a statement of the text, evaluated on the computed results",
}


# -- entries of numbers.json ----------------------------------------------------------------
@dataclass(frozen=True)
class Entry:
    source: str
    quantity: str
    printed: Any
    computed: Any
    agrees: bool
    rule: str
    note: str = ""
    known_discrepancy: bool = False

    @property
    def expected(self) -> bool:
        """A known discrepancy disagrees, every other entry agrees."""
        return self.agrees != self.known_discrepancy

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "quantity": self.quantity,
            "printed": _plain(self.printed),
            "computed": _plain(self.computed),
            "agrees": self.agrees,
            "rule": self.rule,
            "note": self.note,
            "known_discrepancy": self.known_discrepancy,
        }


def _plain(value: Any) -> Any:
    """JSON-ready: numpy scalars and arrays as Python numbers and lists."""
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    return value


def _unit(printed: str) -> float:
    """One unit of the last printed digit: '1.0962' -> 1e-4, '5' -> 1."""
    exponent = Decimal(printed).as_tuple().exponent
    if not isinstance(exponent, int):  # 'n', 'N', 'F': NaN and infinity have no digits
        raise ValueError(f"not a printed number: {printed!r}")
    return float(Decimal(1).scaleb(exponent))


def rounded(source: str, quantity: str, printed: str, computed: float, note: str = "", known: bool = False) -> Entry:
    half = 0.5 * _unit(printed)
    p = float(printed)
    agrees = abs(computed - p) <= half * (1 + 1e-9) + 1e-12 * abs(p)
    return Entry(
        source, quantity, p, float(computed), bool(agrees), f"rounded: |computed - printed| <= {half:g}", note, known
    )


def approximate(
    source: str, quantity: str, printed: str, computed: float, note: str = "", known: bool = False
) -> Entry:
    unit = _unit(printed)
    agrees = abs(computed - float(printed)) <= unit * (1 + 1e-9)
    return Entry(
        source,
        quantity,
        float(printed),
        float(computed),
        bool(agrees),
        f"approximate: |computed - printed| <= {unit:g}",
        note,
        known,
    )


def exact(source: str, quantity: str, printed: float, computed: float, note: str = "", known: bool = False) -> Entry:
    agrees = abs(computed - printed) <= 1e-12 * max(abs(printed), 1e-300)
    return Entry(
        source, quantity, printed, float(computed), bool(agrees), "exact: equal to 1e-12 relative", note, known
    )


def formula(
    source: str,
    quantity: str,
    expression: str,
    names: dict[str, float],
    computed: float,
    note: str = "",
    known: bool = False,
) -> Entry:
    """The printed expression evaluated with `names`; a name it does not define makes it fail."""
    namespace = {"sqrt": math.sqrt, **names}
    try:
        value = float(eval(expression, {"__builtins__": {}}, namespace))  # the expression is ours, not user input
    except NameError as exc:
        value, why = None, f"as printed it cannot be evaluated ({exc})"
    else:
        why = f"as printed it gives {value:.6g}"
    agrees = value is not None and abs(value - computed) <= FORMULA_TOLERANCE * abs(computed)
    return Entry(
        source,
        quantity,
        expression,
        float(computed),
        bool(agrees),
        f"formula: printed expression = computed to {FORMULA_TOLERANCE:g} relative",
        f"{why}; {note}" if note else why,
        known,
    )


def identity(source: str, quantity: str, residual: float, scale: float, note: str = "") -> Entry:
    relative = abs(residual) / scale
    return Entry(
        source,
        quantity,
        0.0,
        float(relative),
        bool(relative <= IDENTITY_TOLERANCE),
        f"identity: residual / sum of |terms| <= {IDENTITY_TOLERANCE:g}",
        note,
    )


def bound(
    source: str,
    quantity: str,
    printed: str,
    computed: float,
    limit: float,
    below: bool = True,
    note: str = "",
    known: bool = False,
) -> Entry:
    agrees = computed < limit if below else computed > limit
    return Entry(source, quantity, printed, float(computed), bool(agrees), f"bound: {printed}", note, known)


def nearly_zero_overshoot(
    source: str, quantity: str, printed: str, computed_pct: float, note: str = "", known: bool = False
) -> Entry:
    return Entry(
        source,
        quantity,
        printed,
        float(computed_pct),
        bool(computed_pct <= SETTLING_BAND_PCT),
        f"nearly zero: overshoot <= {SETTLING_BAND_PCT:g} % (the settling band)",
        note,
        known,
    )


def claim(source: str, quantity: str, holds: bool, computed: Any, note: str = "", known: bool = False) -> Entry:
    return Entry(
        source,
        quantity,
        True,
        computed,
        bool(holds),
        "claim: the statement holds for the computed results",
        note,
        known,
    )


# -- figures --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Series:
    label: str
    x: np.ndarray
    y: np.ndarray
    style: str = "-"


@dataclass(frozen=True)
class Panel:
    title: str
    x_label: str
    y_label: str
    series: tuple[Series, ...]
    x_log: bool = False
    y_log: bool = False
    y_limits: tuple[float, float] | None = None
    lines: tuple[float, ...] = ()  # horizontal reference lines


@dataclass(frozen=True)
class Diagram:
    """A coefficient diagram (Fig. 2 of paper 001); overlays are (label, coefficients, marker)."""

    coefficients: tuple[float, ...]
    gamma: tuple[float, ...]
    gamma_star: tuple[float, ...]
    tau: float
    overlays: tuple[tuple[str, tuple[float, ...], str], ...]
    title: str


@dataclass(frozen=True)
class FigurePlan:
    file: str  # figNN.png, numbered as in the paper
    figure: str
    caption: str
    build: Callable[[], Any] = field(repr=False)  # -> tuple[Panel, ...] or Diagram
    columns: int = 1


@dataclass(frozen=True)
class Reproduction:
    paper: str
    title: str
    figures: tuple[FigurePlan, ...]
    skipped: tuple[tuple[str, str], ...]  # (figure, why it is not drawn)
    entries: Callable[[], list[Entry]] = field(repr=False)


# -- paper 000 ------------------------------------------------------------------------------
class Paper000:
    """Paper 000. Cases as in the text: q of Fig. 9, 0.85 of section 3.3, tau of Fig. 4."""

    Q_FIG9 = (0.25, 0.4, 0.6, 0.8)
    Q_TEXT = 0.85  # section 3.3: "when q is equal with 0.85 in the figures"
    TAU_FIG4 = (0.25, 0.5, 1.0, 1.5, 2.0)  # "tau varying from 0.25 to 2"
    ORDERS_FIG2 = range(4, 11)
    ORDERS_FIG3 = range(2, 11)
    # A drive to check the physical gains (15)-(18): the Jm, Jl, Ks of specs/benchmark-drive.yaml.
    DRIVE = (4.016e-3, 2.4e-3, 39.2)

    def __init__(self) -> None:
        from ..core.drive.twomass import NOMINAL_GAMMA

        self.gamma = NOMINAL_GAMMA

    @cached_property
    def designs(self) -> dict:
        """q -> (design, assessment) of the nominal m-IPD design on the normalized plant (13)."""
        from ..core.drive.assessment import assess_design
        from ..core.drive.twomass import TwoMassPlant, design_mipd

        out = {}
        for q in (*self.Q_FIG9, self.Q_TEXT):
            design = design_mipd(TwoMassPlant.from_q(q), self.gamma)
            out[q] = (design, assess_design(design))
        return out

    @cached_property
    def gamma1(self) -> list:
        from ..core.poly.search import smallest_nonovershooting_gamma1

        return [smallest_nonovershooting_gamma1(n) for n in self.ORDERS_FIG2]

    @cached_property
    def nominal(self) -> dict:
        """order -> the all-pole nominal polynomial [2.5, 2, 2, ...] at tau = 1 (Fig. 3)."""
        from ..core.poly.target import compose_target, preset_ratios

        return {n: compose_target(preset_ratios("nominal", n), tau=1.0) for n in self.ORDERS_FIG3}

    @cached_property
    def q_grid(self) -> dict:
        """tau1, tau2 (32) and the gains (26) on a grid of q from the bound (34) to 0.99 (Figs. 8, 14)."""
        from ..core.drive.twomass import (
            characteristic_coefficients_rows,
            gains_from_coefficients,
            q_lower_bound,
            tau_limits,
            tau_roots_unchecked,
        )

        q = np.linspace(q_lower_bound(self.gamma), 0.99, 300)
        tau1, tau2 = tau_roots_unchecked(q, self.gamma)
        gains = gains_from_coefficients(characteristic_coefficients_rows(q, tau2, self.gamma), q)
        tau_min, tau_max = tau_limits(self.gamma)
        return {"q": q, "tau1": tau1, "tau2": tau2, "gains": gains, "tau_min": tau_min, "tau_max": tau_max}

    @cached_property
    def variations(self) -> dict:
        """q0 -> the designs at q0 on plants with q -10 % and +10 % (Fig. 13)."""
        from ..core.drive.twomass import TwoMassPlant, design_mipd
        from ..core.drive.vary import vary_plant

        return {
            q0: vary_plant(design_mipd(TwoMassPlant.from_q(q0), self.gamma), "q", [-0.1, 0.1]) for q0 in (0.25, 0.8)
        }

    # figures ----------------------------------------------------------------------------
    def fig01(self):
        from ..core.poly.sensitivity import ratio_sensitivities

        result = ratio_sensitivities([2.0] * 4, 1.0)
        w = np.geomspace(1e-2, 1e2, 400)
        magnitude = result.magnitude(w)
        series = tuple(Series(f"|S_gamma{i}|", w, magnitude[i - 1]) for i in range(1, 5))
        return (
            Panel(
                "5th order, gamma_i = 2, tau = 1: sensitivity (6) to each ratio",
                "frequency w [rad/s]",
                "|S_gamma_i(jw)|",
                series,
                x_log=True,
                y_log=True,
            ),
        )

    def fig02(self):
        from ..core.poly.ratios import coefficients_from_ratios
        from ..core.response import step_samples

        orders = np.array([r.order for r in self.gamma1], dtype=float)
        values = np.array([r.gamma1 for r in self.gamma1])
        left = Panel(
            "(a) smallest gamma_1 without overshoot, the others 2",
            "order n",
            "gamma_1",
            (Series("gamma_1", orders, values, "o-"),),
            lines=(2.5,),
        )
        curves = []
        for r in self.gamma1:
            t, y = step_samples(
                [1.0], coefficients_from_ratios([r.gamma1] + [2.0] * (r.order - 2), 1.0), end=5.0, points=300
            )
            curves.append(Series(f"n = {r.order}, gamma_1 = {r.gamma1:.4f}", t, y))
        right = Panel("(b) step responses, tau = 1", "time", "step response", tuple(curves), lines=(1.0,))
        return left, right

    def fig03(self):
        from ..core.response import step_samples

        curves = tuple(
            Series(f"n = {n}", *step_samples([1.0], t.coefficients, end=5.0, points=300))
            for n, t in self.nominal.items()
        )
        return (
            Panel(
                "nominal assignment [2.5, 2, 2, ...], tau = 1, orders 2-10",
                "time",
                "step response",
                curves,
                lines=(1.0,),
            ),
        )

    def fig04(self):
        from ..core.poly.ratios import coefficients_from_ratios
        from ..core.response import step_samples

        curves = []
        for tau in self.TAU_FIG4:
            den = coefficients_from_ratios(self.gamma, tau)
            curves.append(Series(f"tau = {tau:g}", *step_samples([1.0], den, end=10.0, points=300)))
        return (Panel("5th order, [2.5, 2, 2, 2], several tau", "time", "step response", tuple(curves), lines=(1.0,)),)

    def fig06(self):
        w = np.geomspace(0.1, 10.0, 1201)
        curves = []
        for q in self.Q_FIG9:
            # |P_n(jw)| of (13): |1 - w^2| / |w (1 - q w^2)|; infinite at w_r* = 1/sqrt(q) (14).
            with np.errstate(divide="ignore"):
                magnitude = 20 * np.log10(np.abs(1 - w**2) / np.abs(w * (1 - q * w**2)))
            curves.append(Series(f"q = {q:g} (w_r* = {1 / math.sqrt(q):.3g})", w, magnitude))
        return (
            Panel(
                "normalized two-mass model (13): w_a* = 1, w_r* = 1/sqrt(q)",
                "w* (normalized)",
                "|P_n(jw*)| [dB]",
                tuple(curves),
                x_log=True,
                y_limits=(-60.0, 60.0),
            ),
        )

    def fig08(self):
        g = self.q_grid
        q = g["q"]
        series = (
            Series("tau1 (32)", q, g["tau1"]),
            Series("tau2 (32), used", q, g["tau2"]),
            Series("tau_max (30)", q, np.full_like(q, g["tau_max"]), "--"),
            Series("tau_min (31), corrected", q, np.full_like(q, g["tau_min"]), ":"),
        )
        return (Panel("roots of (32), nominal ratios", "q", "tau (normalized)", series),)

    def fig09(self):
        from ..core.drive.assessment import design_curves

        panels = []
        for label, q in zip("abcd", self.Q_FIG9):
            design, assessment = self.designs[q]
            curves = design_curves(design, assessment, points=400)
            panels.append(
                Panel(
                    f"({label}) q = {q:g}, tau2 = {design.tau.value:.4g}",
                    "time (normalized)",
                    "speed / reference",
                    (Series("drive", curves.time, curves.drive), Series("load", curves.time, curves.load)),
                    lines=(1.0,),
                )
            )
        return tuple(panels)

    def _loops(self):
        from ..core.drive.twomass import loop_polynomials

        w = np.geomspace(1e-2, 1e2, 1200)
        for q in (*self.Q_FIG9, self.Q_TEXT):
            design, assessment = self.designs[q]
            num, den = loop_polynomials(q, design.gains)
            yield q, w, np.polyval(num, 1j * w) / np.polyval(den, 1j * w), assessment

    def fig11(self):
        magnitude, phase = [], []
        for q, w, loop, assessment in self._loops():
            pm = assessment.margins.phase_margin_deg
            magnitude.append(Series(f"q = {q:g}", w, 20 * np.log10(np.abs(loop))))
            phase.append(Series(f"q = {q:g}: PM {pm:.3g} deg", w, np.degrees(np.angle(loop)) % 360.0 - 360.0))
        return (
            Panel(
                "|L(jw)| of (35)",
                "w* (normalized)",
                "|L| [dB]",
                tuple(magnitude),
                x_log=True,
                y_limits=(-80.0, 80.0),
                lines=(0.0,),
            ),
            Panel(
                "phase of L (jw-axis poles and zeros make it jump by 180 deg)",
                "w* (normalized)",
                "phase [deg]",
                tuple(phase),
                x_log=True,
                lines=(-180.0,),
            ),
        )

    def fig12(self):
        curves = []
        for q, w, loop, assessment in self._loops():
            curves.append(
                Series(f"q = {q:g}: Mt {assessment.margins.mt:.3g}", w, 20 * np.log10(np.abs(loop / (1 + loop))))
            )
        return (
            Panel(
                "|T(jw)| of (36)",
                "w* (normalized)",
                "|T| [dB]",
                tuple(curves),
                x_log=True,
                y_limits=(-60.0, 30.0),
                lines=(0.0,),
            ),
        )

    def fig13(self):
        from ..core.drive.vary import variation_curves

        panels = []
        labels = iter("abcd")
        for q0, variations in self.variations.items():
            nominal_end = 2.5 * max(self.designs[q0][1].load.settling_time_s, self.designs[q0][1].drive.settling_time_s)
            for v in variations:
                t, load, drive = variation_curves(v, 1.0, nominal_end, points=400)
                state = "" if v.stable else ", unstable"
                panels.append(
                    Panel(
                        f"({next(labels)}) {v.change:+.0%} (nominal q = {q0:g}), q = {v.plant.q:.3g}{state}",
                        "time (normalized)",
                        "speed / reference",
                        (Series("drive", t, drive), Series("load", t, load)),
                        y_limits=(-0.5, 2.0),
                        lines=(1.0,),
                    )
                )
        return tuple(panels)

    def fig14(self):
        g = self.q_grid
        gains = g["gains"]
        series = tuple(Series(f"{name}*", g["q"], getattr(gains, name)) for name in ("Kp", "Ki", "Kd", "Td"))
        return (Panel("normalized m-IPD gains (26) at tau2, nominal ratios", "q", "gain", series, lines=(0.0,)),)

    def figures(self) -> tuple[FigurePlan, ...]:
        return (
            FigurePlan(
                "fig01.png", "Fig. 1", "Magnitude of sensitivity functions to the variation of gamma_i", self.fig01
            ),
            FigurePlan("fig02.png", "Fig. 2", "gamma_1 for nonovershooting step responses, orders 4-10", self.fig02, 2),
            FigurePlan("fig03.png", "Fig. 3", "Step responses, orders 2-10, nominal assignment", self.fig03),
            FigurePlan("fig04.png", "Fig. 4", "Step responses of the 5th-order system with various tau", self.fig04),
            FigurePlan("fig06.png", "Fig. 6", "Bode magnitude plots for the normalized two-mass model", self.fig06),
            FigurePlan("fig08.png", "Fig. 8", "Solutions of tau versus q under nominal assignment", self.fig08),
            FigurePlan(
                "fig09.png", "Fig. 9", "Step responses of drive and load, q = 1/4, 0.4, 0.6, 0.8", self.fig09, 2
            ),
            FigurePlan(
                "fig11.png", "Fig. 11", "Bode plots of the loop transfer functions with various q", self.fig11, 2
            ),
            FigurePlan(
                "fig12.png", "Fig. 12", "Bode magnitude of the complementary sensitivity with various q", self.fig12
            ),
            FigurePlan("fig13.png", "Fig. 13", "Step responses with q variation of -10 % and +10 %", self.fig13, 2),
            FigurePlan("fig14.png", "Fig. 14", "m-IPD controller parameters versus q", self.fig14),
        )

    # numbers ----------------------------------------------------------------------------
    def entries(self) -> list[Entry]:
        return [*self._all_pole(), *self._two_mass(), *self._robustness()]

    def _all_pole(self) -> list[Entry]:
        from ..core.poly.analysis import magnitude_shape
        from ..core.poly.ratios import coefficients_from_ratios
        from ..core.poly.sensitivity import ratio_sensitivities
        from ..core.response import step_metrics

        out = []
        peaks = ratio_sensitivities([2.0] * 4, 1.0).peak
        out.append(
            claim(
                "Fig. 1, section 2.1",
                "lower-index ratios dominate: max|S_gamma_i| falls as i grows (5th order, gamma_i = 2)",
                bool(np.all(np.diff(peaks) < 0)),
                [float(p) for p in peaks],
            )
        )
        for r in self.gamma1:
            out.append(
                approximate(
                    "Fig. 2, section 2.1",
                    f'smallest non-overshooting gamma_1, order {r.order} ("close to 2.5")',
                    "2.5",
                    r.gamma1,
                    "criterion: overshoot below 1e-6 of the final value, exact step response",
                )
            )
        for n, t in self.nominal.items():
            out.append(
                nearly_zero_overshoot(
                    "Fig. 3, section 2.1",
                    f"overshoot, order {n}, [2.5, 2, 2, ...]",
                    "zero or nearly zero",
                    t.response.overshoot_pct,
                )
            )
        shapes = [magnitude_shape(t.coefficients).monotone for t in self.nominal.values()]
        out.append(
            claim(
                "Appendix A, section 2.1",
                "no resonant peak: |G(jw)| decreases monotonically, orders 2-10 under [2.5, 2, 2, ...]",
                all(shapes),
                all(shapes),
                "decided exactly on |P(jw)|^2 (A.1)-(A.5)",
            )
        )
        unit = self.nominal[5].response
        out.append(
            rounded(
                "eq. (8), section 2.2",
                "10-90 % rise time, 5th order, [2.5, 2, 2, 2], tau = 1",
                "1.0962",
                unit.rise_time_s,
                f"the exact 10-90 % rise time is {unit.rise_time_s:.4f}; 1.0962 probably comes from a "
                f"coarse simulation grid (the 4th-order nominal system gives "
                f"{self.nominal[4].response.rise_time_s:.4f})",
                known=True,
            )
        )

        # Fig. 4: by (3) the rise time is tau times that at tau = 1; each tau simulated on its own.
        def rise_time(tau: float) -> float:
            metrics = step_metrics([1.0], coefficients_from_ratios(self.gamma, tau))
            if metrics is None:  # the nominal polynomial is Hurwitz at every tau
                raise VerificationError(f"internal check failed: the nominal system at tau = {tau} is not stable")
            return metrics.rise_time_s

        ratios = [rise_time(tau) / (tau * unit.rise_time_s) for tau in self.TAU_FIG4]
        worst = max(abs(r - 1) for r in ratios)
        out.append(
            claim(
                "Fig. 4, eq. (3)",
                "the response is sped up by 1/tau: rise time = tau x rise time at tau = 1, tau = 0.25 ... 2",
                worst <= 1e-9,
                worst,
                "computed: largest relative deviation",
            )
        )
        return out

    def _two_mass(self) -> list[Entry]:
        return [*self._physical_drive(), *self._fig9_equations(), *self._tau_and_figures()]

    def _physical_drive(self) -> list[Entry]:
        """(10)-(14) and (15)-(18) on a physical drive, checked on its physical closed loop."""
        from ..core.drive.twomass import TwoMassPlant, design_mipd

        jm, jl, ks = self.DRIVE
        plant = TwoMassPlant(jm, jl, ks)
        design = design_mipd(plant, self.gamma)
        return [*self._plant_formulas(plant), *self._gain_formulas(plant, design), self._physical_loop(plant, design)]

    def _plant_formulas(self, plant) -> list[Entry]:
        """(14), (11) and (13) on the physical drive."""
        out = []
        jm = plant.Jm
        q, wa = plant.q, plant.omega_a
        out.append(
            formula(
                "eq. (14), section 3.1",
                "w_r*/w_a* of the drive Jm, Jl, Ks = 4.016e-3, 2.4e-3, 39.2 (from (10))",
                "1 / sqrt(q)",
                {"q": q},
                plant.omega_r / plant.omega_a,
            )
        )
        s_star = 0.7  # any point off the poles: (11) is (9) with s = w_a s*
        s = wa * s_star
        out.append(
            formula(
                "eq. (11), section 3.1",
                "P of (9) at s = 0.7 w_a, the drive above",
                "q / Jm / wa * (x**2 + 1) / (q * x**3 + x)",
                {"q": q, "Jm": jm, "wa": wa, "x": s_star},
                (s**2 + wa**2) / (jm * s * (s**2 + plant.omega_r**2)),
            )
        )
        out.append(
            formula(
                "eq. (13), section 3.1",
                "leading coefficient of the denominator of P_n (the q of (11))",
                "a",
                {},
                q,
                "(11) shows q s*^3 + s*; the transcription of (13) reads a for q",
                known=True,
            )
        )
        return out

    def _gain_formulas(self, plant, design) -> list[Entry]:
        """(15)-(18): the physical gains of the drive from the normalized ones."""
        out = []
        jm, q, wa = plant.Jm, plant.q, plant.omega_a
        physical = _physical_gains(plant, self.gamma, design.tau.value)
        star = design.gains
        given = {
            "Kp_star": star.Kp,
            "Ki_star": star.Ki,
            "Kd_star": star.Kd,
            "Td_star": star.Td,
            "Jm": jm,
            "q": q,
            "wa": wa,
        }
        printed = {
            "Kp": "Kp_star * Jm * wa / q",
            "Ki": "Ki_star * Jm * wa**2 / q",
            "Kd": "Kd_star * Jm / a",
            "Td": "Td_star / wa",
        }
        for number, name in zip((15, 16, 17, 18), ("Kp", "Ki", "Kd", "Td")):
            known = name == "Kd"
            note = "from the drive's physical closed loop (9) with the ratios and tau/w_a assigned; " + (
                f"K_d* J_m / q = {star.Kd * jm / q:.6g}, by the normalization of (15), (16), (18)" if known else ""
            )
            out.append(
                formula(
                    f"eq. ({number}), section 3.2",
                    f"physical {name} of the drive",
                    printed[name],
                    given,
                    getattr(physical, name),
                    note.rstrip("; "),
                    known=known,
                )
            )
        return out

    def _physical_loop(self, plant, design) -> Entry:
        """The physical loop of the tool's gains (15)-(18) has the assigned ratios and tau/w_a."""
        from ..core.poly.ratios import characteristic_ratios, time_constant

        jm, wa = plant.Jm, plant.omega_a
        g = design.physical_gains
        wr = plant.omega_r
        loop = [
            jm * g.Td,
            jm + g.Kd,
            jm * wr**2 * g.Td + g.Kp,
            jm * wr**2 + g.Ki + g.Kd * wa**2,
            g.Kp * wa**2,
            g.Ki * wa**2,
        ]
        error = max(
            np.max(np.abs(characteristic_ratios(loop) / np.asarray(self.gamma) - 1)),
            abs(float(time_constant(loop)) / design.tau_physical_s - 1),  # one polynomial: a float
        )
        return identity(
            "eqs. (9), (15)-(18)",
            "ratios and tau of the drive's physical loop with the gains (15)-(18) (relative error)",
            error,
            1.0,
            "(17) read as K_d = K_d* J_m / q",
        )

    def _fig9_equations(self) -> list[Entry]:
        """(26)-(28) at the Fig. 9 designs."""
        out = []
        ranks, residual27, residual28 = set(), 0.0, 0.0
        for q9 in self.Q_FIG9:
            d, _ = self.designs[q9]
            a5, a4, a3, a2, a1, a0 = d.coefficients
            matrix = np.array(
                [[0, 1, 0, 0], [1, 0, 0, 0], [0, 1, 1, 0], [1, 0, 0, 1], [0, 0, 1, 0], [0, 0, 0, q9]], float
            )
            rhs = np.array([a0, a1, a2 - 1, a3, a4 - q9, a5])
            ranks.add((int(np.linalg.matrix_rank(matrix)), int(np.linalg.matrix_rank(np.column_stack((matrix, rhs))))))
            residual27 = max(residual27, abs(a2 - 1 - a0 - (a4 - q9)) / (abs(a2) + 1 + abs(a0) + abs(a4) + q9))
            residual28 = max(residual28, abs(a3 - a1 - a5 / q9) / (abs(a3) + abs(a1) + abs(a5 / q9)))
        for which, label in ((0, "coefficient matrix"), (1, "augmented matrix at tau2")):
            found = sorted({r[which] for r in ranks})
            out.append(
                Entry(
                    "eq. (26), section 3.2",
                    f"rank of the {label}, q = 1/4, 0.4, 0.6, 0.8",
                    4,
                    found[0] if len(found) == 1 else found,
                    found == [4],
                    "exact: the same integer",
                )
            )
        out.append(
            identity("eq. (27), section 3.2", "a2 - 1 - a0 - (a4 - q) at the designs of Fig. 9", residual27, 1.0)
        )
        out.append(identity("eq. (28), section 3.2", "a3 - a1 - a5/q at the designs of Fig. 9", residual28, 1.0))
        return out

    def _tau_and_figures(self) -> list[Entry]:
        """tau_min, tau_max, tau1, tau2 and the bound on q, (30)-(34), and the claims of Figs. 8 and 9."""
        from ..core.drive.twomass import q_lower_bound, tau_limits, tau_roots

        g1, g2, g3, g4 = self.gamma
        names = {"g1": g1, "g2": g2, "g3": g3, "g4": g4}
        out = []
        tau_min, tau_max = tau_limits(self.gamma)
        out.append(
            formula(
                "eq. (30), section 3.2",
                "tau_max, nominal ratios",
                "g1 * g2 * sqrt((1 + sqrt(1 - 4 / (g3 * g2**2 * g1))) / 2 * g3)",
                names,
                tau_max,
                "the larger root of the denominator of (29)",
            )
        )
        out.append(
            formula(
                "eq. (31), section 3.2",
                "tau_min, nominal ratios",
                "g1 * g2 * sqrt((1 - sqrt(1 - 4 / (g3 * g2**2 * g1))) / 2) * g3",
                names,
                tau_min,
                "misprint: gamma_3 belongs inside the outer square root, as in (30); the corrected "
                "value is the smaller root of the denominator of (29)",
                known=True,
            )
        )
        q6 = 0.6
        a, b = (1 / q6) / (g4 * g3**2 * g2**3 * g1**4), -1 / (g2 * g1**2)
        roots = np.sqrt(np.sort(np.roots([a, b, 1.0]).real))
        tau1, tau2 = tau_roots(q6, self.gamma)
        out.append(
            Entry(
                "eq. (32), section 3.2",
                "tau2, tau1 at q = 0.6 (roots of the printed quadratic in tau^2)",
                [float(r) for r in roots],
                [tau2, tau1],
                bool(np.allclose(roots, [tau2, tau1], rtol=FORMULA_TOLERANCE, atol=0)),
                f"formula: printed equation = computed to {FORMULA_TOLERANCE:g} relative",
            )
        )
        # (33) -> (34): the discriminant b^2 - 4ac of (32) vanishes where q = 4/(g4 g3^2 g2^3 g1^4) / b^2.
        out.append(
            exact(
                "eq. (34), section 3.2",
                "smallest q with real tau, nominal ratios",
                0.25,
                q_lower_bound(self.gamma),
                "holds for the nominal ratios, as the paper states; for any ratios the bound is 4/(g4 g3^2 g2)",
            )
        )
        return [*out, *self._figure_claims(tau_min, tau_max)]

    def _figure_claims(self, tau_min: float, tau_max: float) -> list[Entry]:
        """The claims of Figs. 8 and 9 on tau2 and the responses, and the rebuilt loops' ratios and tau."""
        from ..core.poly.ratios import characteristic_ratios, time_constant

        out = []
        grid = self.q_grid
        inside = bool(np.all((tau_min < grid["tau2"]) & (grid["tau2"] < tau_max)))
        out.append(
            claim(
                "Fig. 8, section 3.2",
                "tau2 lies within (tau_min, tau_max) for every q from 1/4 to 0.99",
                inside,
                inside,
            )
        )
        falling = bool(np.all(np.diff(grid["tau2"]) < 0))
        out.append(
            claim(
                "Fig. 8, section 3.2",
                'tau2 falls as q grows ("speed of response accelerated with a large q")',
                falling,
                falling,
            )
        )
        for q9 in self.Q_FIG9:
            _, assessment = self.designs[q9]
            worst = max(assessment.load.overshoot_pct, assessment.drive.overshoot_pct)
            out.append(
                nearly_zero_overshoot(
                    "Fig. 9, section 3.2", f"overshoot of drive and load speed, q = {q9:g}", "nearly zero", worst
                )
            )
        rises = [self.designs[q9][1].load.rise_time_s for q9 in self.Q_FIG9]
        faster = bool(np.all(np.diff(rises) < 0))
        out.append(
            claim(
                "Fig. 9, section 3.2",
                "the load speed rises faster for larger q (q = 1/4, 0.4, 0.6, 0.8)",
                faster,
                [float(r) for r in rises],
                "computed: 10-90 % rise times, normalized",
            )
        )
        # The designed loops have exactly the assigned ratios and tau.
        for q9 in self.Q_FIG9:
            d, _ = self.designs[q9]
            error = max(
                np.max(np.abs(characteristic_ratios(d.coefficients) / np.asarray(self.gamma) - 1)),
                abs(time_constant(d.coefficients) / d.tau.value - 1),
            )
            out.append(
                identity(
                    "eqs. (19)-(25), section 3.2",
                    f"ratios and tau of the rebuilt loop, q = {q9:g} (relative error)",
                    error,
                    1.0,
                )
            )
        return out

    def _robustness(self) -> list[Entry]:
        out = []
        design, assessment = self.designs[self.Q_TEXT]
        pm = assessment.margins.phase_margin_deg
        out.append(
            Entry(
                "section 3.3",
                'phase margin of L(s) at q = 0.85 ("nearly zero")',
                "nearly zero",
                pm,
                bool(abs(pm) < DEGENERATE_PHASE_MARGIN_DEG),
                f"nearly zero: |phase margin| < {DEGENERATE_PHASE_MARGIN_DEG:g} deg",
                f"imprecise: {pm:.3g} deg is small (the loop is fragile, as the paper says) but not zero",
                known_discrepancy=True,
            )
        )
        from ..core.drive.twomass import loop_polynomials

        num, den = loop_polynomials(self.Q_TEXT, design.gains)
        x = 0.5j
        loop = np.polyval(num, x) / np.polyval(den, x)
        printed_t = (
            (x**2 + 1)
            * np.polyval([design.gains.Kd, design.gains.Kp, design.gains.Ki], x)
            / np.polyval(design.coefficients, x)
        )
        out.append(
            identity(
                "eq. (36), section 3.3",
                "T of (36) minus L/(1 + L) of (35) at s* = 0.5j, q = 0.85",
                abs(printed_t - loop / (1 + loop)),
                abs(printed_t) + abs(loop / (1 + loop)),
            )
        )
        mts = [self.designs[q][1].margins.mt for q in (*self.Q_FIG9, self.Q_TEXT)]
        rising = bool(np.all(np.diff(mts) > 0))
        out.append(
            claim(
                "Fig. 12, section 3.3",
                "max|T| grows with q (q = 1/4, 0.4, 0.6, 0.8, 0.85)",
                rising,
                [float(m) for m in mts],
            )
        )
        low, high = self.variations[0.25], self.variations[0.8]
        robust_low = all(
            v.stable and max(v.load.overshoot_pct, v.drive.overshoot_pct) <= SETTLING_BAND_PCT for v in low
        )
        fragile_high = any(
            (not v.stable) or max(v.load.overshoot_pct, v.drive.overshoot_pct) > SETTLING_BAND_PCT for v in high
        )
        out.append(
            claim(
                "Fig. 13, section 3.3",
                "q varied by -10 %/+10 %: nominal q = 1/4 stays stable without overshoot, nominal q = 0.8 deteriorates",
                robust_low and fragile_high,
                {
                    f"q0 = {q0:g}, {v.change:+.0%}": "unstable"
                    if not v.stable
                    else f"overshoot {max(v.load.overshoot_pct, v.drive.overshoot_pct):.3g} %"
                    for q0, vs in self.variations.items()
                    for v in vs
                },
            )
        )
        kd = self.designs[0.8][0].gains.Kd
        out.append(bound("Fig. 14, section 3.3", 'K_d* at q = 0.8 ("a large negative K_d*")', "< 0", kd, 0.0))
        return out


def _physical_gains(plant, gamma: Sequence[float], tau_normalized: float):
    """The m-IPD gains in physical units, solved from the physical closed loop, without (15)-(18).

    Plant (9) and controller (Kd s^2 + Kp s + Ki)/(s (Td s + 1)) close the loop
        Jm Td s^5 + (Jm + Kd) s^4 + (Jm w_r^2 Td + Kp) s^3 + (Jm w_r^2 + Ki + Kd w_a^2) s^2 + Kp w_a^2 s + Ki w_a^2.
    With the ratios and tau_p = tau*/w_a assigned, c_k = c_0 tau_p^k u_k (A.8), so
    c_1/c_0 gives Kp = Ki tau_p, the s^4 and s^5 rows give Kd and Td, and the s^2 row gives c_0.
    """
    from ..core.drive.twomass import MipdGains
    from ..core.poly.ratios import coefficients_from_ratios

    jm, wa, wr = plant.Jm, plant.omega_a, plant.omega_r
    tau = tau_normalized / wa
    u = coefficients_from_ratios(gamma, 1.0, 1.0)[::-1]  # u_0 .. u_5
    c0 = jm * (wr**2 - wa**2) / (tau**2 * u[2] - 1 / wa**2 - tau**4 * u[4] * wa**2)
    ki = c0 / wa**2
    return MipdGains(Kp=ki * tau, Ki=ki, Kd=c0 * tau**4 * u[4] - jm, Td=c0 * tau**5 * u[5] / jm)


# -- paper 001 ------------------------------------------------------------------------------
class Paper001:
    """Paper 001: the PID example of section 2.4 and the 8th-order example of section 3.2."""

    AP = (0.25, 1.0, 2.0, 1.5, 0.0)  # A_p(s) = 0.25 s^4 + s^3 + 2 s^2 + 1.5 s
    BP = (1.0,)
    GAINS = {"l1": "1", "k2": "0.5", "k1": "1", "k0": "0.2"}
    PRINTED_P = ("0.25", "1", "2", "2", "1", "0.2")
    PRINTED_ALPHA = ("2", "2", "2", "2.5")  # alpha_4 .. alpha_1
    PRINTED_ALPHA_STAR = ("0.5", "1", "0.9", "0.5")  # alpha_4* .. alpha_1*
    EIGHTH_ALPHA = ("2.2", "1.695", "1.555", "1.521", "1.555", "1.695", "2.2")  # alpha_1 .. alpha_7
    EIGHTH_TAU = 2.83
    EIGHTH_P = ("0.006", "0.011", "0.089", "0.432", "1.348", "2.763", "3.64", "2.83", "1")  # a_8 .. a_0
    # Where the paper's figures are off (the notes say by how much).
    TRUNCATED_ALPHA = {3, 5}  # 1.55563 printed as 1.555
    MISPRINTED_COEFFICIENTS = {8}  # 0.006 for 0.000601
    IMPRECISE_COEFFICIENTS = {5}  # 0.432 for 0.43266

    @cached_property
    def pid(self):
        """P = Ac Ap + Bc Bp with the printed gains (Ac = l1 s, Bc = k2 s^2 + k1 s + k0)."""
        l1, k2, k1, k0 = (float(self.GAINS[k]) for k in ("l1", "k2", "k1", "k0"))
        ac_ap = np.polymul([l1, 0.0], self.AP)
        bc_bp = np.polymul([k2, k1, k0], self.BP)
        return ac_ap, bc_bp, np.polyadd(ac_ap, bc_bp)

    @cached_property
    def eighth(self):
        """The 8th-order target from the printed ratios and tau = 2.83 (eq. 7), and its step metrics."""
        from ..core.poly.ratios import coefficients_from_ratios
        from ..core.response import step_metrics

        coefficients = coefficients_from_ratios([float(a) for a in self.EIGHTH_ALPHA], self.EIGHTH_TAU)
        return coefficients, step_metrics([1.0], coefficients)

    def fig02(self):
        from ..core.poly.ratios import characteristic_ratios, stability_limits, time_constant

        ac_ap, bc_bp, p = self.pid
        gamma = characteristic_ratios(p)
        return Diagram(
            tuple(p),
            tuple(gamma),
            tuple(stability_limits(gamma)),
            time_constant(p),
            (("Ac Ap (o)", tuple(ac_ap), "o"), ("Bc Bp (squares)", tuple(bc_bp), "s")),
            "PID example of section 2.4: P = 0.25 s^5 + s^4 + 2 s^3 + 2 s^2 + s + 0.2",
        )

    def fig04(self):
        from ..core.response import step_samples

        coefficients, metrics = self.eighth
        t, y = step_samples([1.0], coefficients, end=10.0, points=500)
        return (
            Panel(
                f"8th-order target: overshoot {metrics.overshoot_pct:.2g} %, 2 % settling "
                f"{metrics.settling_time_s:.3g} s",
                "time [s]",
                "step response",
                (Series("G(s)", t, y),),
                lines=(1.0, 0.98, 1.02),
            ),
        )

    def fig05(self):
        coefficients, _ = self.eighth
        poles = np.roots(coefficients)
        return (
            Panel(
                "closed-loop poles of the 8th-order target",
                "real part",
                "imaginary part",
                (Series("poles", poles.real, poles.imag, "x"),),
            ),
        )

    def figures(self) -> tuple[FigurePlan, ...]:
        return (
            FigurePlan("fig02.png", "Fig. 2", "A coefficient diagram (the PID example)", self.fig02),
            FigurePlan("fig04.png", "Fig. 4", "Step response (the 8th-order example)", self.fig04),
            FigurePlan("fig05.png", "Fig. 5", "Closed loop pole locations (the 8th-order example)", self.fig05),
        )

    def entries(self) -> list[Entry]:
        return [*self._example(), *self._example_solved(), *self._eighth_order()]

    def _example(self) -> list[Entry]:
        """Section 2.4: P of the example, its ratios (2), tau (3), (15) and the limits (4)."""
        from ..core.poly.ratios import characteristic_ratios, stability_limits, time_constant

        out = []
        _, _, p = self.pid
        for k, (printed, value) in enumerate(zip(self.PRINTED_P, p)):
            out.append(
                rounded(
                    "section 2.4",
                    f"a_{5 - k} of P = Ac Ap + Bc Bp with l1, k2, k1, k0 = 1, 0.5, 1, 0.2",
                    printed,
                    value,
                )
            )
        out.append(
            exact(
                "section 2.4",
                "highest index of the list {a_i} = [a_4 ... a_0]",
                4,
                len(p) - 1,
                "the list has six coefficients, a_5 ... a_0: P has degree 5",
                known=True,
            )
        )
        alpha = characteristic_ratios(p)[::-1]  # alpha_4 .. alpha_1
        for k, (printed, value) in enumerate(zip(self.PRINTED_ALPHA, alpha)):
            out.append(rounded("section 2.4, eq. (2)", f"alpha_{4 - k}", printed, value))
        tau = float(time_constant(p))  # one polynomial: a float
        out.append(rounded("section 2.4, eq. (3)", "tau = a1/a0", "5", tau))
        out.append(
            rounded(
                "eq. (15), Proposition",
                "tau = -sum 1/s_i over the roots of P",
                "5",
                float(-np.sum(1 / np.roots(p)).real),
            )
        )
        star = stability_limits(characteristic_ratios(p))[::-1]
        for k, (printed, value) in enumerate(zip(self.PRINTED_ALPHA_STAR, star)):
            out.append(rounded("section 2.4, eq. (4)", f"alpha_{4 - k}*", printed, value))
        return out

    def _example_solved(self) -> list[Entry]:
        """Section 2.4: the example rerun, Ac = s fixed, Bc unknown, nominal ratios, tau unknown (9)."""
        from ..core.general.diophantine import solve

        out = []
        solved = solve(list(self.AP), list(self.BP), [1.0, 0.0], ["k2", "k1", "k0"], [2.5, 2.0, 2.0, 2.0])
        if len(solved.solutions) == 1:
            solution = solved.solutions[0]
            for name in ("k2", "k1", "k0"):
                out.append(
                    rounded(
                        "section 2.4, eq. (9)",
                        f"{name} solved from the nominal ratios, l1 = 1",
                        self.GAINS[name],
                        solution.controller[name],
                        "the Diophantine equation (9) with alpha = [2.5, 2, 2, 2] and tau unknown",
                    )
                )
            out.append(rounded("section 2.4, eq. (9)", "tau solved from the nominal ratios", "5", solution.tau))
        else:
            out.append(
                claim(
                    "section 2.4, eq. (9)", "one solution of (9) for the nominal ratios", False, len(solved.solutions)
                )
            )

        return out

    def _eighth_order(self) -> list[Entry]:
        """Section 3.2: Theorem 5 (ii) with alpha_1 = 2.2, n = 8, and the example's target."""
        from ..core.poly.analysis import magnitude_shape, theorem5_ratios
        from ..core.poly.ratios import coefficients_from_ratios, is_hurwitz
        from ..core.poly.target import unit_step_metrics

        out = []
        exact_alpha = theorem5_ratios(8, 2.2)
        for k in range(2, 8):
            printed, value = self.EIGHTH_ALPHA[k - 1], exact_alpha[k - 1]
            known = k in self.TRUNCATED_ALPHA
            out.append(
                rounded(
                    "section 3.2, Theorem 5 (ii)",
                    f"alpha_{k}, n = 8, alpha_1 = 2.2",
                    printed,
                    value,
                    f"imprecise: Theorem 5 (ii) gives {value:.5f}, which rounds to {value:.3f}" if known else "",
                    known=known,
                )
            )
        coefficients, metrics = self.eighth
        exact_coefficients = coefficients_from_ratios(exact_alpha, self.EIGHTH_TAU)
        printed_stable = is_hurwitz([float(c) for c in self.EIGHTH_P])
        for k, printed in enumerate(self.EIGHTH_P[:7]):
            index = 8 - k
            value, other = coefficients[k], exact_coefficients[k]
            note = f"from the printed ratios and tau = 2.83 by (7): {value:.6g}; from the exact ratios: {other:.6g}"
            if index == 8:
                note = (
                    f"misprint: {note}; the printed polynomial is "
                    f"{'Hurwitz' if printed_stable else 'unstable (exact Routh test)'}"
                )
            elif index in self.IMPRECISE_COEFFICIENTS:
                note = f"imprecise in the last digit: {note}"
            out.append(
                rounded(
                    "section 3.2, example",
                    f"a_{index} of the 8th-order target",
                    printed,
                    value,
                    note,
                    known=index in self.MISPRINTED_COEFFICIENTS | self.IMPRECISE_COEFFICIENTS,
                )
            )
        monotone = magnitude_shape(exact_coefficients).monotone
        out.append(
            claim(
                "section 3.2, Theorem 5",
                "|G(jw)| of the 8th-order target decreases monotonically",
                monotone,
                monotone,
                "decided exactly on |P(jw)|^2, Theorem 5 (ii) ratios",
            )
        )
        unit = unit_step_metrics([float(a) for a in self.EIGHTH_ALPHA])
        scaled = abs(metrics.settling_time_s / (self.EIGHTH_TAU * unit.settling_time_s) - 1)
        out.append(
            claim(
                "section 3.2, Theorem 4, Step 3",
                "settling time at tau = 2.83 is 2.83 times that at tau = 1",
                scaled <= 1e-9,
                scaled,
                "computed: relative deviation, each tau simulated on its own",
            )
        )
        out.append(
            bound("section 3.2, example", "overshoot of the 8th-order target, %", "< 1 %", metrics.overshoot_pct, 1.0)
        )
        out.append(
            approximate(
                "section 3.2, example",
                '2 % settling time of the 8th-order target, s ("approximately 5 sec")',
                "5",
                metrics.settling_time_s,
            )
        )
        return out


def reproduction(paper: str) -> Reproduction:
    source: Paper000 | Paper001
    skipped: tuple[tuple[str, str], ...]
    if paper == "paper000":
        source = Paper000()
        skipped = (
            ("Fig. 5", "block diagram of the two-mass model"),
            ("Fig. 7", "block diagram of m-IPD control"),
            ("Fig. 10", "block diagram transformations"),
        )
    elif paper == "paper001":
        source = Paper001()
        skipped = (
            ("Fig. 1", "block diagram of the two-parameter configuration"),
            ("Fig. 3", "a sketch of the straight-line approximation of |G(jw)|, for no particular polynomial"),
        )
    else:
        raise ValueError(f"unknown paper {paper!r}: one of {', '.join(PAPERS)}")
    return Reproduction(paper, TITLES[paper], source.figures(), skipped, source.entries)


def summary(paper: str, figures: Sequence[FigurePlan], skipped, entries: Sequence[Entry]) -> dict[str, Any]:
    """The content of numbers.json."""
    unexpected = [e for e in entries if not e.expected]
    return {
        "paper": paper,
        "title": TITLES[paper],
        "figures": [{"file": f.file, "figure": f.figure, "caption": f.caption} for f in figures],
        "skipped": [{"figure": f, "reason": why} for f, why in skipped],
        "rules": RULES,
        "entries": [e.to_dict() for e in entries],
        "counts": {
            "entries": len(entries),
            "agree": sum(e.agrees for e in entries),
            "known_discrepancies": sum(e.known_discrepancy for e in entries),
            "unexpected": len(unexpected),
        },
    }
