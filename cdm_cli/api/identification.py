"""`identify` (``cdm identify``): the damped two-mass model fitted to a measured frequency
response, and its report.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ArgumentError
from ._shared import _json_data
from ._systems import _drive_plant

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    from control import TransferFunction

    from ..core.drive.identify import DriveFit
    from ..io.frf import FrequencyResponse


# -- cdm identify ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class IdentifyReport:
    """The damped two-mass model fitted to a measured frequency response, as ``cdm identify`` reports it.

    Attributes
    ----------
    fit : DriveFit
        The identified drive, the fit's quality and each parameter's 1-sigma relative error.
    measured : FrequencyResponse
        The measurement: frequencies in rad/s, complex response in rad/s per N m, its source.
    """

    fit: DriveFit
    measured: FrequencyResponse

    @property
    def controller(self) -> str:
        """The controller family the identified spec proposes: m-ipd when q admits the nominal
        m-IPD design (34), else ip."""
        from ..core.drive.twomass import NOMINAL_GAMMA, q_lower_bound

        return "m-ipd" if self.fit.q >= q_lower_bound(NOMINAL_GAMMA) else "ip"

    @property
    def warnings(self) -> tuple[str, ...]:
        """A residual that follows a pattern along frequency: an effect the model lacks."""
        from ..core.drive.identify import SYSTEMATIC_CORRELATION, systematic_note

        return (systematic_note(self.fit),) if self.fit.residual_correlation > SYSTEMATIC_CORRELATION else ()

    @property
    def describes_data(self) -> bool:
        """The fitted model describes the measurement to within the rms limits (else ``cdm identify`` exits 1)."""
        return self.fit.describes_data

    def curves(self) -> Any:
        """The measured and fitted responses and their residuals, sampled for a Bode comparison (`FitCurves`)."""
        from ..core.drive.identify import fit_curves

        return fit_curves(self.fit, self.measured.omega, self.measured.response)

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm identify -f json``."""
        from ..report.identify import identify_to_dict

        m = self.measured
        return _json_data(identify_to_dict(self.fit, m.source, float(m.omega[0]), float(m.omega[-1])))

    def to_spec(self, name: str | None = None, date: str | None = None, command: str | None = None) -> str:
        """The identified design spec, YAML text as ``cdm identify -o FILE`` writes it.

        `name` defaults to the measurement's file name, `date` to today (ISO), and `command`
        (how the spec was made, in its header comment) to a call of this function.
        """
        import datetime

        from ..report.identify import identified_spec

        source = self.measured.source
        if name is None:
            name = Path(source).stem if not source.startswith("<") else "identified-drive"
        date = date or datetime.date.today().isoformat()
        return identified_spec(self.to_dict(), name, date, command or f"cdm_cli.identify({source!r})", self.controller)

    def to_control(self) -> dict[str, TransferFunction]:
        """``plant``: torque command to motor speed of the identified drive, torque lag included;
        the delay e^(-s delay_s) is left out (``control.pade`` approximates it)."""
        return {"plant": _drive_plant(self.fit.plant)}


def identify(
    measurement: str | os.PathLike[str] | tuple[Any, Any],
    *,
    with_lag: bool = False,
    with_delay: bool = False,
    fix: Mapping[str, float] | None = None,
    columns: Mapping[str, str] | None = None,
) -> IdentifyReport:
    """Fit the damped two-mass drive to a measured frequency response (``cdm identify``).

    The model is wm/Tm = (Jl s^2 + cs s + Ks) / (s (Jm Jl s^2 + cs J s + Ks J)), J = Jm + Jl,
    times 1/(T s + 1) with `with_lag` and e^(-s Td) with `with_delay`; the fit is least
    squares on the complex log (log-magnitude and phase), started from the notch and peak of
    |G| w and its asymptotes.

    Parameters
    ----------
    measurement : str, os.PathLike or (array, array)
        A CSV file with a header (frequency_hz or omega_rad_s; magnitude_db or magnitude with
        phase_deg, or real and imag), ``-`` for standard input; or the pair (omega in rad/s,
        complex response in rad/s per N m). At least 20 points.
    with_lag, with_delay : bool
        Also fit the torque loop 1/(T s + 1), and a measurement delay.
    fix : mapping, optional
        Parameters held at known values, in SI units: Jm, Jl, Ks, cs, torque_lag_s, delay_s.
    columns : mapping, optional
        Other column names of the CSV mapped to the accepted ones (a name to ``skip`` ignores it).

    Returns
    -------
    IdentifyReport
        ``to_dict()`` is the JSON of ``cdm identify``, ``to_spec()`` the design spec it writes.

    Raises
    ------
    SpecError
        An unreadable or malformed measurement (with its line and column), or a bad `fix`.
    InfeasibleDesign
        The data do not determine a parameter: no notch or peak inside the band, or a 1-sigma
        relative error over 50 %.

    References
    ----------
    Paper 000 [000]_: the two-mass model (9) and its anti-resonance and resonance (10), with
    the damping cs the paper's design leaves out.

    Examples
    --------
    A response computed from a known drive gives the drive back:

    >>> import numpy as np
    >>> from cdm_cli import identify
    >>> from cdm_cli.core.drive.as_built import DrivePlant
    >>> w = np.geomspace(2 * np.pi, 2 * np.pi * 1000, 200)
    >>> drive = DrivePlant(Jm=4.016e-3, Jl=2.4e-3, Ks=39.2, cs=0.01)
    >>> report = identify((w, drive.frequency_response(w)))
    >>> data = report.to_dict()
    >>> [round(data["plant"][k], 6) for k in ("Jm", "Jl", "Ks", "cs")], data["fit"]["describes_data"]
    ([0.004016, 0.0024, 39.2, 0.01], True)
    >>> report.controller
    'm-ipd'
    """
    from ..core.drive.identify import BadMeasurement, UndeterminedParameter, fit_drive
    from ..io.frf import FrequencyResponse, read_frf

    if isinstance(measurement, tuple):
        import numpy as np

        try:
            omega, response = (np.asarray(part) for part in measurement)
            omega = omega.astype(float)
            response = response.astype(complex)
        except (TypeError, ValueError):
            raise ArgumentError("{measurement}: expected (omega, response) arrays of numbers", "measurement") from None
        measured = FrequencyResponse(omega, response, "<arrays>", ())
    elif isinstance(measurement, (str, os.PathLike)):
        measured = read_frf(measurement, dict(columns or {}))
    else:
        raise ArgumentError(
            f"{{measurement}}: expected a path or (omega, response), got {type(measurement).__name__}", "measurement"
        )
    try:
        fit = fit_drive(measured.omega, measured.response, with_lag, with_delay, dict(fix or {}))
    except (BadMeasurement, UndeterminedParameter) as exc:
        raise type(exc)(f"{measured.source}: {exc}") from None
    return IdentifyReport(fit, measured)
