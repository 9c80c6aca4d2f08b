"""The sampled speed controller as firmware runs it: one program, run by `cdm simulate
--sample-time` and written out by `cdm export` (core.drive.codegen), so that both do the same
arithmetic in the same order.

The continuous m-IPD controller of paper 000, (15)-(18), in physical units is
    u = [Ki (r - y)/s - (Kp + Kd s) y] / (Td s + 1),
y the measured motor speed. Each of its three parts is discretized by Tustin,
s = (2/T)(1 - z^-1)/(1 + z^-1), which is a substitution, so the whole is the
Tustin transform of C_r and C_y that core.drive.discrete.sample_design analyses:
    integral  I[k] = I[k-1] + (Ki T/2) (e[k] + e[k-1]),         e = r - y,
    filter    1/(Td s + 1) -> b_f (1 + z^-1)/(1 - a_f z^-1),
              a_f = (2 Td - T)/(2 Td + T),  b_f = T/(2 Td + T),
    derivative Kd s/(Td s + 1) -> c_d (1 - z^-1)/(1 - a_f z^-1),  c_d = 2 Kd/(2 Td + T),
which share the filter's pole, so that with w = I - Kp y
    u[k] = a_f u[k-1] + b_f (w[k] + w[k-1]) - c_d (y[k] - y[k-1]).
With Td = 0 (the IP controller, Kd = 0) u = w. The state kept is J = I - Kp r, so that
w = J + Kp e: near the reference I ~ Kp r, and in float the small increments of a large I
were lost (2.4e-4 N m off after 6000 samples on specs/measured-drive.yaml); J stays near the
load torque, and J[k] = J[k-1] - Kp (r[k] - r[k-1]) + (Ki T/2)(e[k] + e[k-1]).

The same controller in parallel form with a derivative filter (partial fractions of C_y):
    C_y = Ki/s + Kp' + Kd' s/(Td s + 1),  Kp' = Kp - Ki Td,  Kd' = Kd - Kp' Td,
    C_r = Ki/s - Ki Td/(Td s + 1).

The torque limit acts on the command u (before the torque loop), torque = min(max(u, -Tmax), Tmax).
Anti-windup of the integral (the names of `cdm simulate --anti-windup`):
  * clamp (conditional integration): when the new command lies beyond the limit and the error
    drives it further (u > Tmax with e > 0, or u < -Tmax with e < 0), the integral I keeps its
    previous value (J moves with the reference only) and the command is computed again with it;
  * back-calculation: the integral also tracks the limited command,
    I[k] = I[k-1] + (Ki T/2)(e[k] + e[k-1]) + (T/Tt)(torque[k-1] - u[k-1]), the discrete
    form of I' = Ki e + (torque - u)/Tt; the tracking time Tt defaults to sqrt(Kd/Ki) for m-IPD
    (sqrt(Ti Td) with Ti = Kp/Ki and Td = Kd/Kp, the rule of Astrom and Hagglund), to Kp/Ki
    where that is not positive;
  * none: the integral runs on; only the output is limited.
The limit is reached only where it is given; without one the command is the output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from ...errors import CdmError

if TYPE_CHECKING:
    from .twomass import MipdGains

AntiWindup = Literal["clamp", "back-calculation", "none"]
ANTI_WINDUP_MODES: tuple[str, ...] = ("clamp", "back-calculation", "none")


# -- the program: a few assignments, rendered into Python and C by core.drive.codegen -----------------
@dataclass(frozen=True)
class Ref:
    """A name: an input (reference, motor_speed), a constant, a local, or a state field (state=True)."""

    name: str
    state: bool = False


@dataclass(frozen=True)
class Op:
    """A binary operation (+, -, *, >, <, and, or), always written with parentheses."""

    op: str
    left: Expr
    right: Expr


@dataclass(frozen=True)
class Num:
    """A literal number."""

    value: float


@dataclass(frozen=True)
class Negate:
    operand: Expr


@dataclass(frozen=True)
class Choose:
    """condition ? then : otherwise."""

    condition: Expr
    then: Expr
    otherwise: Expr


Expr = Ref | Num | Op | Negate | Choose


@dataclass(frozen=True)
class Let:
    """Declare a local (first assignment) or, with state=True, set a state field."""

    name: str
    value: Expr
    state: bool = False
    reassigned: bool = False  # a local assigned again later (not const in C)


@dataclass(frozen=True)
class Assign:
    """Assign a local declared before."""

    name: str
    value: Expr


@dataclass(frozen=True)
class When:
    condition: Expr
    body: tuple[Statement, ...]


@dataclass(frozen=True)
class Constant:
    name: str
    value: float
    meaning: str  # with its unit


@dataclass(frozen=True)
class StateField:
    name: str
    meaning: str


@dataclass(frozen=True)
class Program:
    constants: tuple[Constant, ...]
    state: tuple[StateField, ...]
    body: tuple[Statement, ...]  # the last value named `torque` is returned


Statement = Let | Assign | When


def _add(a: Expr, b: Expr) -> Op:
    return Op("+", a, b)


def _sub(a: Expr, b: Expr) -> Op:
    return Op("-", a, b)


def _mul(a: Expr, b: Expr) -> Op:
    return Op("*", a, b)


@dataclass(frozen=True)
class SampledController:
    """The m-IPD controller (or IP) sampled every sample_time_s by Tustin, in physical units:
    Ki N m/rad, Kp N m s/rad, Kd N m s^2/rad, Td s; torque_max N m or None (module docstring)."""

    sample_time_s: float
    Ki: float
    Kp: float
    Kd: float
    Td: float
    torque_max: float | None = None
    anti_windup: str = "clamp"
    tracking_time_s: float | None = None  # back-calculation only; None: the default

    def __post_init__(self) -> None:
        if self.anti_windup not in ANTI_WINDUP_MODES:
            raise CdmError(f"anti-windup {self.anti_windup!r}: expected one of {', '.join(ANTI_WINDUP_MODES)}")
        if self.Td == 0 and self.Kd != 0:
            raise CdmError(
                "the i-pd controller has a pure derivative (Td = 0), which has no sampled form; "
                "use m-ipd, whose filter 1/(Td s + 1) makes it proper"
            )

    @classmethod
    def from_gains(
        cls,
        gains: MipdGains,
        sample_time_s: float,
        torque_max: float | None = None,
        anti_windup: str = "clamp",
        tracking_time_s: float | None = None,
    ) -> SampledController:
        return cls(
            sample_time_s=float(sample_time_s),
            Ki=float(gains.Ki),
            Kp=float(gains.Kp),
            Kd=float(gains.Kd),
            Td=float(gains.Td),
            torque_max=torque_max,
            anti_windup=anti_windup,
            tracking_time_s=tracking_time_s,
        )

    @property
    def tracking_time(self) -> float:
        """Tt of back-calculation: the given one, else sqrt(Kd/Ki), else Kp/Ki (module docstring)."""
        if self.tracking_time_s is not None:
            return self.tracking_time_s
        if self.Kd / self.Ki > 0:
            return math.sqrt(self.Kd / self.Ki)
        return self.Kp / self.Ki

    @property
    def filtered(self) -> bool:
        return self.Td > 0

    @property
    def limited(self) -> bool:
        return self.torque_max is not None

    def parallel_form(self) -> dict[str, float]:
        """Kp' = Kp - Ki Td, Kd' = Kd - Kp' Td of C_y = Ki/s + Kp' + Kd' s/(Td s + 1) (module docstring)."""
        kp = self.Kp - self.Ki * self.Td
        return {"Ki": self.Ki, "Kp": kp, "Kd": self.Kd - kp * self.Td, "Tf": self.Td}

    def constants(self) -> tuple[Constant, ...]:
        T, td = self.sample_time_s, self.Td
        items = [
            Constant("ki_half", self.Ki * T / 2.0, "Ki T/2, N m/rad per rad/s of error"),
            Constant("kp", self.Kp, "Kp, N m s/rad"),
        ]
        if self.filtered:
            items += [
                Constant("a_f", (2.0 * td - T) / (2.0 * td + T), "filter pole (2 Td - T)/(2 Td + T), 1"),
                Constant("b_f", T / (2.0 * td + T), "filter gain T/(2 Td + T), 1"),
                Constant("c_d", 2.0 * self.Kd / (2.0 * td + T), "derivative 2 Kd/(2 Td + T), N m s/rad"),
            ]
        if self.torque_max is not None:
            items.append(Constant("torque_max", float(self.torque_max), "torque limit, N m"))
            if self.anti_windup == "back-calculation":
                items.append(Constant("k_track", T / self.tracking_time, "T/Tt, back-calculation gain, 1"))
        return tuple(items)

    def state_fields(self) -> tuple[StateField, ...]:
        fields = [
            StateField("integral", "J = I - Kp r, I the integral Ki int(r - y) dt, N m"),
            StateField("reference", "r[k-1], rad/s"),
            StateField("error", "e[k-1] = r - y, rad/s"),
        ]
        if self.filtered:
            fields += [
                StateField("speed", "y[k-1], rad/s"),
                StateField("filter_input", "w[k-1] = I - Kp y, N m"),
                StateField("command", "u[k-1], the filter's output (before the limit), N m"),
            ]
        elif self.limited and self.anti_windup == "back-calculation":
            fields.append(StateField("command", "u[k-1] before the limit, N m"))
        if self.limited and self.anti_windup == "back-calculation":
            fields.append(StateField("torque", "torque[k-1], the limited command, N m"))
        return tuple(fields)

    def program(self) -> Program:
        """The step: inputs `reference`, `motor_speed`; returns `torque` (module docstring)."""
        r, y = Ref("reference"), Ref("motor_speed")

        def s(name: str) -> Ref:
            return Ref(name, state=True)

        k = Ref
        clamp = self.limited and self.anti_windup == "clamp"
        body: list[Statement] = [Let("e", _sub(r, y))]
        # J = I - Kp r is kept instead of I: near the reference I ~ Kp r, and the increments of a
        # large I are lost in float; J stays near the load torque. The reference change moves it.
        moved = _sub(s("integral"), _mul(k("kp"), _sub(r, s("reference"))))
        increment = _mul(k("ki_half"), _add(Ref("e"), s("error")))
        integral = _add(moved, increment)
        if self.limited and self.anti_windup == "back-calculation":
            integral = _add(integral, _mul(k("k_track"), _sub(s("torque"), s("command"))))
        body.append(Let("integral", integral, reassigned=clamp))

        def command_of() -> list[tuple[str, Expr]]:
            w = _add(Ref("integral"), _mul(k("kp"), Ref("e")))
            if not self.filtered:
                return [("u", w)]
            u = _sub(
                _add(_mul(k("a_f"), s("command")), _mul(k("b_f"), _add(Ref("w"), s("filter_input")))),
                _mul(k("c_d"), _sub(y, s("speed"))),
            )
            return [("w", w), ("u", u)]

        body += [Let(name, value, reassigned=clamp) for name, value in command_of()]
        if clamp:
            high = Op("and", Op(">", Ref("u"), k("torque_max")), Op(">", Ref("e"), Num(0.0)))
            low = Op("and", Op("<", Ref("u"), Negate(k("torque_max"))), Op("<", Ref("e"), Num(0.0)))
            again = [Assign("integral", moved)] + [Assign(name, value) for name, value in command_of()]
            body.append(When(Op("or", high, low), tuple(again)))
        if self.limited:
            limit = k("torque_max")
            body.append(
                Let(
                    "torque",
                    Choose(
                        Op(">", Ref("u"), limit),
                        limit,
                        Choose(Op("<", Ref("u"), Negate(limit)), Negate(limit), Ref("u")),
                    ),
                )
            )
        else:
            body.append(Let("torque", Ref("u")))
        updates = {
            "integral": Ref("integral"),
            "reference": r,
            "error": Ref("e"),
            "speed": y,
            "filter_input": Ref("w"),
            "command": Ref("u"),
            "torque": Ref("torque"),
        }
        body += [Let(f.name, updates[f.name], state=True) for f in self.state_fields()]
        return Program(self.constants(), self.state_fields(), tuple(body))
