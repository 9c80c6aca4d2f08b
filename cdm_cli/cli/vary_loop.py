"""`cdm vary` on a loop spec: the controller held, one plant parameter varied (cdmtb's ACC robustness study)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from .common import Format, emit
from ..errors import SpecError


def _fixed_controller(loaded, path: Path):
    """(Ac, [Bck]) as numbers: the spec's, or the one solution of its gamma/tau or target at the nominal
    parameters when the coefficients are names."""
    ac, feedback = list(loaded.controller.Ac), loaded.feedback()
    names = loaded.unknowns()
    if not names:
        return ac, feedback
    if loaded.gamma is None and loaded.target_polynomial is None:
        raise SpecError(f"{path}: controller: {', '.join(names)} are unknowns and the spec gives neither gamma nor "
                        "target_polynomial to solve for them; give numbers or the ratios")
    from ..core.diophantine import solve, solve_target

    den, num, a, b = loaded.problem()
    if loaded.target_polynomial is not None:
        result = solve_target(den, num, a, b, loaded.target_polynomial, loaded.a0)
    else:
        result = solve(den, num, a, b, loaded.ratios(), loaded.tau)
    if len(result.solutions) != 1:
        taus = ", ".join(f"{s.tau:.6g}" for s in result.solutions)
        raise SpecError(f"{path}: the design has {len(result.solutions)} solutions (tau = {taus}); give tau, or "
                        "the controller as numbers, to say which one is held")
    values = result.solutions[0].controller
    fill = lambda p: [values[c] if isinstance(c, str) else c for c in p]  # noqa: E731
    return fill(ac), [fill(b) for b in feedback]


def vary_loop_spec(spec: Path | str, param: str, change: tuple[float, float], points: int, with_range: bool, format: Format,
                   output: Optional[Path], plot: Optional[Path]) -> None:
    from ..core.multi_output import verdict
    from ..core.parametric import parameter_range, vary_loop
    from ..report.general import loop_variation_rows, parameter_range_to_dict, variation_tables
    from ..spec import load_loop_spec

    import numpy as np

    if plot is not None:
        from ..plots import check_picture_path

        check_picture_path(plot)
    low, high = change
    if isinstance(spec, str):  # the YAML text read from standard input
        from ..api import load_spec

        loaded = load_spec(spec, kind="loop")
    else:
        loaded = load_loop_spec(spec)
    parameters = dict(loaded.parameters or {})
    if param not in parameters:
        known = ", ".join(parameters) or "none (add a parameters: mapping and use its names in the plant)"
        raise SpecError(f"--param {param}: not a parameter of {spec} (parameters: {known})")
    ac, feedback = _fixed_controller(loaded, spec)

    def problem_at(value: float):
        den, nums, _, _ = loaded.problem({param: value})
        return den, (nums if loaded.plant.outputs is not None else [nums]), ac, feedback

    nominal = parameters[param]
    if nominal == 0:
        raise SpecError(f"--param {param}: its nominal value is 0, so relative changes (--range) cannot move it; "
                        "give it a non-zero nominal value")
    rows = vary_loop(problem_at, param, nominal, np.linspace(low, high, points), loaded.plant.output_names())
    data = {"name": loaded.name, "parameter": param, "nominal": nominal, "outputs": loaded.plant.output_names(),
            "controller": {"Ac": ac, "Bc": feedback},
            "rows": loop_variation_rows(rows),
            "stability_range": parameter_range_to_dict(parameter_range(problem_at, param, nominal))
            if with_range else None}
    emit(data, format, output, variation_tables, rows=data["rows"])
    if plot is not None:
        from ..core.parametric import variation_curves
        from ..plots import loop_variation_figure

        settled = [e.settling_time for r in rows if r.reference for e in r.reference.values()]
        end = 1.5 * max(settled) if settled and max(settled) > 0 else None
        label = lambda r: f"{param} = {r.value:.4g}"  # noqa: E731
        curves = [(label(r), *variation_curves(problem_at, r, end)) for r in rows if r.stable and end]
        loop_variation_figure(curves, loaded.plant.output_names(), param, plot,
                              [label(r) for r in rows if not r.stable])
    failed = [(r, verdict(r.stable, r.margins)) for r in rows]
    for r, problem in failed:
        if problem:
            sys.stderr.write(f"cdm: {param} = {r.value:.6g}: the loop is {problem}\n")
    if any(problem for _, problem in failed) or (with_range and data["stability_range"]["nominal_interval"] is None):
        raise typer.Exit(1)
