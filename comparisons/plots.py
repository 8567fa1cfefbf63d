"""Figures of a model comparison, like Meyer+23 §5 / Appendix (Figs. model_stable_energy,
model_stable_euler, model_unstable_*): both models on every panel.

* ``energy.png``: secondary, orbit and total energy (top to bottom), each normalised by the model's
  own value at the common pre-impact equilibrium state (note §E.9), vs time in years;
* ``euler.png``: the 1-2-3 Euler angles theta1, theta2, theta3 [deg], unwrapped (note §E.6);
* ``differences.png``: hifi - simple of the three angles [deg] (wrapped) and of the three energies
  (normalised by |simple's reference value|);
* ``libration_envelope.png``: the windowed max |theta3| of both models with the linear and
  exponential damping fits (comparisons.metrics).

matplotlib is imported lazily with the Agg backend (DESIGN.md layering).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fidelity.io_util import atomic_path
from fidelity.units import YEAR_S

from . import metrics as M

__all__ = ["write_figures", "FIGURES", "pyplot", "save_figure"]

FIGURES = ("energy.png", "euler.png", "differences.png", "libration_envelope.png")
_STYLE = {0: dict(color="tab:blue", lw=0.6, alpha=0.8), 1: dict(color="tab:orange", lw=0.6)}
_NAMES = {"simple": "sphere–ellipsoid (simple)", "hifi": "polyhedron–ellipsoid (hifi)"}


def pyplot():
    """matplotlib.pyplot with the non-interactive Agg backend (imported lazily: DESIGN.md layering)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi: int = 120) -> str:
    """Write ``fig`` as a PNG to ``path`` atomically (fidelity.io_util.atomic_path) and close it;
    returns ``str(path)``."""
    plt = pyplot()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format="png")
    finally:
        plt.close(fig)
    return str(path)


def _name(lab: str) -> str:
    return _NAMES.get(lab, lab)


def _model_lines(ax, ty, labels, values, extra_values) -> None:
    """One line per model (``values[label]`` against ``ty``; the baseline drawn last, on top) and a
    dashed black line per further trajectory (``extra_values[label]``, possibly shorter)."""
    for i, lab in reversed(list(enumerate(labels))):
        ax.plot(ty, values[lab], label=_name(lab), **_STYLE[i])
    for lab, v in extra_values.items():
        ax.plot(ty[:len(v)], v, color="k", lw=0.8, ls="--", label=lab)


def _finish_stack(fig, axes, title: str, path: Path) -> str:
    """Legend on the top panel, time axis on the bottom one, title; save (:func:`save_figure`, 120 dpi)."""
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time [yr]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def write_figures(out_dir, t, tables, labels, ref_energies, metrics, extra=None) -> dict:
    """Write the four PNGs into ``out_dir``; returns ``{name: path}``.

    t : (n,) aligned times [s]; tables : {label: columns}; labels : (baseline, other);
    ref_energies : {label: {column: J}}; metrics : comparisons.metrics.compare_metrics output;
    extra : optional {label: (columns, {energy column: normalisation J})} of further trajectories on
    the same sample grid (the external reference), drawn in black on energy.png and euler.png.
    """
    extra = extra or {}
    plt = pyplot()
    out = Path(out_dir)
    n = t.size
    ty = t / YEAR_S
    files = {}

    # ---------------------------------------------------------------- energies
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.0), sharex=True)
    for ax, (col, title) in zip(axes, (("energy_secondary_J", "secondary energy"), ("energy_orbit_J", "orbit energy"),
                                       ("energy_total_J", "total energy"))):
        _model_lines(ax, ty, labels, {lab: np.asarray(tables[lab][col][:n]) / ref_energies[lab][col] for lab in labels},
                     {lab: np.asarray(tb[col][:min(n, len(tb[col]))]) / en[col] for lab, (tb, en) in extra.items()})
        ax.set_ylabel(f"{title} / pre-impact")
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.grid(alpha=0.3)
    files["energy_png"] = _finish_stack(fig, axes, "Energies normalised by their pre-impact equilibrium values "
                                        "(note §E.9)", out / "energy.png")

    # ---------------------------------------------------------------- Euler angles
    ang = {lab: M.angles_deg({c: np.asarray(tables[lab][c][:n]) for c, _, _ in M.ANGLES}) for lab in labels}
    ang_x = {lab: M.angles_deg({c: np.asarray(tb[c][:min(n, len(tb[c]))]) for c, _, _ in M.ANGLES})
             for lab, (tb, _) in extra.items()}
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.0), sharex=True)
    for ax, (col, sym, name) in zip(axes, M.ANGLES):
        _model_lines(ax, ty, labels, {lab: ang[lab][col] for lab in labels},
                     {lab: ang_x[lab][col] for lab in extra})
        ax.set_ylabel(f"$\\theta_{sym[-1]}$ ({name}) [deg]")
        ax.grid(alpha=0.3)
    files["euler_png"] = _finish_stack(fig, axes, "1-2-3 Euler angles of the secondary w.r.t. the synchronous frame "
                                       "(note §E.6)", out / "euler.png")

    # ---------------------------------------------------------------- differences
    a, b = labels
    fig, axes = plt.subplots(3, 2, figsize=(11.0, 8.0), sharex=True)
    for ax, (col, sym, name) in zip(axes[:, 0], M.ANGLES):
        ax.plot(ty, M.wrap_deg(ang[b][col] - ang[a][col]), color="0.3", lw=0.5)
        ax.set_ylabel(f"$\\Delta\\theta_{sym[-1]}$ [deg]")
        ax.grid(alpha=0.3)
    for ax, (col, title) in zip(axes[:, 1], (("energy_secondary_J", "secondary"), ("energy_orbit_J", "orbit"),
                                             ("energy_total_J", "total"))):
        ref = abs(ref_energies[a][col])
        ax.plot(ty, (np.asarray(tables[b][col][:n]) - np.asarray(tables[a][col][:n])) / ref, color="0.3", lw=0.5)
        ax.set_ylabel(f"$\\Delta E$ {title} / |E$_{{pre}}$|")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [yr]")
    fig.suptitle(f"Differences {b} − {a}", fontsize=10)
    fig.tight_layout()
    files["differences_png"] = save_figure(fig, out / "differences.png")

    # ---------------------------------------------------------------- libration envelope
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    th3 = metrics["angles"]["theta3"]
    for i, lab in enumerate(labels):
        env = th3[lab]["envelope"]
        te = np.asarray(env["t_s"]) / YEAR_S
        A = np.asarray(env["amplitude_deg"])
        col = _STYLE[i]["color"]
        ax.plot(te, A, "o", ms=2.5, color=col, label=f"{_name(lab)}: max |θ3| per {env['window_s'] / 86400:.3g} d")
        lin, ex = th3[lab]["linear"], th3[lab]["exponential"]
        if np.isfinite(lin["slope_deg_per_yr"]):
            ax.plot(te, lin["A0_deg"] + lin["slope_deg_per_yr"] * (te - ty[0]), "-", color=col, lw=1,
                    label=f"linear {lin['slope_deg_per_yr']:.3g} deg/yr")
        if np.isfinite(ex["rate_per_yr"]):
            ax.plot(te, ex["A0"] * np.exp(-ex["rate_per_yr"] * (te - ty[0])), "--", color=col, lw=1,
                    label=f"exp. rate {ex['rate_per_yr']:.3g} /yr")
    ax.set_xlabel("time [yr]")
    ax.set_ylabel("θ3 libration amplitude [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("In-plane libration envelope and damping fits", fontsize=10)
    fig.tight_layout()
    files["libration_envelope_png"] = save_figure(fig, out / "libration_envelope.png")
    return files
