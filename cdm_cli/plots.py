"""Results -> matplotlib figures (Agg backend), saved as PNG or SVG. Computes nothing."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import SpecError

PICTURE_SUFFIXES = (".png", ".svg")


def check_picture_path(path: Path) -> None:
    """Refuse a picture path before any work is done: wrong suffix or missing folder."""
    if path.suffix.lower() not in PICTURE_SUFFIXES:
        raise SpecError(f"{path}: a picture must end in .png or .svg")
    if not path.resolve().parent.is_dir():
        raise SpecError(f"{path}: the folder {path.resolve().parent} does not exist")


def _save(figure, path: Path) -> None:
    """Write the picture whole or not at all: a temporary file renamed into place."""
    target = path.resolve()
    handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=path.suffix)
    os.close(handle)
    try:
        figure.savefig(temporary, format=path.suffix.lower()[1:], dpi=130, bbox_inches="tight")
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def sweep_figure(columns: dict, meta: dict, x_name: str, x_label: str, path: Path) -> None:
    """Fig. 8 (tau1, tau2 with the limits), Fig. 14 (gains) and the robustness, against x."""
    import numpy as np

    plt = _pyplot()
    x = np.asarray(columns[x_name], dtype=float)
    feasible = np.asarray(columns["feasible"], dtype=bool)
    figure, (ax_tau, ax_gain, ax_pm) = plt.subplots(3, 1, figsize=(8, 10), sharex=True)
    figure.suptitle(f"Nominal m-IPD design, gamma = {meta['gamma']}")

    ax_tau.plot(x, columns["tau1"], label="tau1 (32)")
    ax_tau.plot(x, columns["tau2"], label="tau2 (32), used")
    for value, name, style in ((meta["tau_max"], "tau_max (30)", "--"), (meta["tau_min"], "tau_min (31)", ":")):
        if np.isfinite(value):
            ax_tau.axhline(value, color="gray", linestyle=style, label=name)
    ax_tau.set_ylabel("time constant tau (normalized)")
    ax_tau.set_title("time constants (Fig. 8)", fontsize=10)

    for name in ("Kp", "Ki", "Kd", "Td"):
        ax_gain.plot(x, columns[name], label=f"{name}*")
    ax_gain.axhline(0.0, color="black", linewidth=0.6)
    ax_gain.set_ylabel("normalized gain")
    ax_gain.set_title("m-IPD gains (Fig. 14)", fontsize=10)

    ax_pm.plot(x, columns["phase_margin_deg"], color="tab:blue", label="phase margin")
    ax_pm.set_ylabel("phase margin [deg]", color="tab:blue")
    ax_ms = ax_pm.twinx()
    ax_ms.plot(x, columns["ms"], color="tab:red", label="Ms = max|S|")
    ax_ms.set_ylabel("Ms", color="tab:red")
    ax_ms.set_yscale("log")
    ax_pm.set_title("robustness of the loop (35)", fontsize=10)
    ax_pm.set_xlabel(x_label)

    for axis in (ax_tau, ax_gain, ax_pm):
        axis.grid(True, alpha=0.3)
        if not feasible.all():
            axis.fill_between(x, 0, 1, where=~feasible, transform=axis.get_xaxis_transform(),
                              color="gray", alpha=0.15, label="infeasible" if axis is ax_tau else None)
    if x_name == "q" and x.min() <= meta["q_bound"] <= x.max():
        for axis in (ax_tau, ax_gain, ax_pm):
            axis.axvline(meta["q_bound"], color="black", linestyle="--", linewidth=0.8)
        ax_tau.annotate(f"bound (34): q = {meta['q_bound']:.3g}", (meta["q_bound"], 0.04),
                        xycoords=("data", "axes fraction"), xytext=(4, 0), textcoords="offset points",
                        fontsize=8, va="bottom")
    ax_tau.legend(fontsize=8, loc="center right")
    ax_gain.legend(fontsize=8, loc="best")
    lines = ax_pm.get_legend_handles_labels()[0] + ax_ms.get_legend_handles_labels()[0]
    ax_pm.legend(lines, [line.get_label() for line in lines], fontsize=8, loc="upper right")
    _save(figure, path)
    plt.close(figure)
