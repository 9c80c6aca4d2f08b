"""The drive as built: shaft damping, load friction, torque-loop lag and speed-measurement delay.

Paper 000 designs for the ideal plant (9). The mechanics with damping are
    Jm dwm/dt = Tm - Ts,    Jl dwl/dt = Ts - TL - bl wl,
    Ts = Ks theta + cs (wm - wl),    dtheta/dt = wm - wl,
with motor torque Tm, load torque TL and shaft torque Ts. Eliminating theta
gives, with J = Jm + Jl, the common denominator
    D(s) = Jm Jl s^3 + (cs J + bl Jm) s^2 + (Ks J + cs bl) s + Ks bl
and the four transfer functions
    wm/Tm = (Jl s^2 + (cs + bl) s + Ks) / D      wl/Tm = (cs s + Ks) / D
    wm/TL = -(cs s + Ks) / D                     wl/TL = -(Jm s^2 + cs s + Ks) / D.
With cs = bl = 0, wm/Tm is (9). The torque loop acts as 1/(T s + 1) on Tm and
the speed measurement as e^{-s Td}; both are kept apart from the mechanics so
that margins can treat the delay exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DrivePlant:
    """Two-mass mechanics in SI units, with the torque lag and measurement delay in s."""

    Jm: float  # motor inertia, kg m^2
    Jl: float  # load inertia, kg m^2
    Ks: float  # shaft stiffness, N m/rad
    cs: float = 0.0  # shaft damping, N m s/rad
    bl: float = 0.0  # load viscous friction, N m s/rad
    torque_lag_s: float = 0.0
    delay_s: float = 0.0

    @classmethod
    def from_resonances(
        cls, omega_a: float, omega_r: float, Jm: float | None = None, J: float | None = None, **losses: float
    ) -> DrivePlant:
        """From a measured anti-resonance and resonance (rad/s) and Jm or J = Jm + Jl.

        By (10) and (12), q = Jm/J = (w_a/w_r)^2, so Jl = Jm (1/q - 1) and Ks = Jl w_a^2.
        """
        if (Jm is None) == (J is None):
            raise ValueError("give exactly one of Jm and J")
        if not 0.0 < omega_a < omega_r:
            raise ValueError("need 0 < omega_a < omega_r")
        q = (omega_a / omega_r) ** 2
        if Jm is not None:
            motor, load = Jm, Jm * (1.0 / q - 1.0)
        elif J is not None:
            motor = q * J
            load = J - motor
        else:  # refused above; the branches tell the type checker which one was given
            raise ValueError("give exactly one of Jm and J")
        return cls(Jm=motor, Jl=load, Ks=load * omega_a**2, **losses)

    @property
    def ideal(self) -> bool:
        """True when the plant is paper 000's model (9): no damping, friction, lag or delay."""
        return self.cs == self.bl == self.torque_lag_s == self.delay_s == 0.0

    def denominator(self) -> np.ndarray:
        """D(s), highest power first (module docstring)."""
        J = self.Jm + self.Jl
        return np.array(
            [self.Jm * self.Jl, self.cs * J + self.bl * self.Jm, self.Ks * J + self.cs * self.bl, self.Ks * self.bl]
        )

    def torque_numerators(self) -> dict[str, np.ndarray]:
        """Numerators over D(s) from the motor torque Tm to the motor and load speeds."""
        return {"drive": np.array([self.Jl, self.cs + self.bl, self.Ks]), "load": np.array([0.0, self.cs, self.Ks])}

    def load_torque_numerators(self) -> dict[str, np.ndarray]:
        """Numerators over D(s) from the load torque TL to the motor and load speeds."""
        return {"drive": -np.array([0.0, self.cs, self.Ks]), "load": -np.array([self.Jm, self.cs, self.Ks])}

    def torque_lag(self) -> np.ndarray:
        """Denominator T s + 1 of the torque loop, highest power first."""
        return np.array([self.torque_lag_s, 1.0]) if self.torque_lag_s > 0 else np.array([1.0])

    def frequency_response(self, omega: np.ndarray, output: str = "drive") -> np.ndarray:
        """Speed over torque command at s = j omega, with the torque lag and measurement delay."""
        s = 1j * np.asarray(omega, dtype=float)
        mechanics = np.polyval(self.torque_numerators()[output], s) / np.polyval(self.denominator(), s)
        frequency_response: np.ndarray = mechanics / np.polyval(self.torque_lag(), s) * np.exp(-s * self.delay_s)
        return frequency_response
