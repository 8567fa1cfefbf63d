"""The external reference as a third trajectory of ``fidelity compare --reference REF.json``.

The format, reader, replay and the difference metrics are in :mod:`fidelity.reference` (the fidelity
layer, so that ``fidelity check`` replays the shared GUBAS runs through the same code). This module
adds what the comparison needs on top: the report section (``report.json`` ``reference``, a
Markdown table), the limits of the reference's checks in ``fidelity/thresholds.toml`` (entries
``reference.<code>.<name>.<model>.<metric>``, e.g. the GUBAS runs), the recording of the reference
(``/reference/...`` through the recorders' public ``set_meshes`` / ``write_batch``) and the figure
``reference.png`` (each model minus the reference vs time).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np

from fidelity.reference import METRICS, REL_METRICS, Reference, check_prefix, reference_differences, reference_table
from fidelity.units import DAY_S

from .report import fmt_number

__all__ = ["LABEL", "reference_section", "reference_verdict", "record_reference", "write_reference_figure",
           "markdown_section", "limits"]

#: Label of the reference in recordings, tables and figures.
LABEL = "reference"
_UNITS = {"roll_rad": "rad", "pitch_rad": "rad", "yaw_rad": "rad", "separation_m": "m", "a_m": "m", "e": "1",
          "position_m": "m", "energy_total": "1 (rel. to E_total(0))"}


def limits(ref: Reference, labels: Mapping[str, str]) -> dict:
    """``{label: {metric: (value, reason) or None}}`` from the fidelity-check thresholds file."""
    from fidelity.checks.core import load_thresholds

    th = load_thresholds()
    out = {}
    for lab, model in labels.items():
        out[lab] = {}
        for m in METRICS + REL_METRICS:
            e = th.entries.get(f"{check_prefix(ref)}.{model}.{m}")
            out[lab][m] = None if e is None else (e.value, e.reason)
    return out


def reference_section(ref: Reference, tables: Mapping[str, Mapping], models: Mapping[str, str], checked: dict) -> dict:
    """The ``reference`` block of report.json.

    ``name``, ``code``, ``file``, ``n_samples``, ``duration_s``, ``consistency`` (our diagnostics of the
    reference's own states: angle residuals, potential and energies at identical states), and per
    model label ``models.<label>`` = :func:`fidelity.reference.reference_differences` plus ``limits``
    and ``passed`` per metric where ``fidelity/thresholds.toml`` has a check for this reference.
    ``checked``: the result of :func:`fidelity.reference.consistency` (run before the integration).
    """
    lim = limits(ref, models)
    sec = {"name": ref.name, "code": ref.code, "file": str(ref.path), "data_file": str(ref.data_path),
           "n_samples": int(ref.t.size), "duration_s": ref.duration_s, "order": ref.order,
           "threshold_prefix": check_prefix(ref), "consistency": checked, "models": {}}
    for lab, tb in tables.items():
        d = reference_differences(ref, tb)
        d["model"] = models[lab]
        d["limits"], d["passed"], d["reasons"] = {}, {}, {}
        for m in METRICS + REL_METRICS:
            v = d["max_abs_diff"].get(m) if m in METRICS else d["max_rel_diff"].get(m)
            L = lim[lab][m]
            d["limits"][m] = None if L is None else L[0]
            d["reasons"][m] = None if L is None else L[1]
            d["passed"][m] = None if (L is None or v is None) else bool(math.isfinite(v) and v <= L[0])
        sec["models"][lab] = d
    return sec


def reference_verdict(verdict: dict, section: dict) -> dict:
    """The verdict of a reference comparison: the reference's limits decide.

    The simple-vs-hifi checks of ``[compare]`` are set for the Meyer+23 §5 set-up (the hifi
    equilibrium + the beta = 3 impact, thresholds.toml); from an arbitrary reference state their
    reasons do not hold, so they are reported with ``passed = None`` and that reason (values kept).
    ``overall``: "fail" if any model misses a reference limit, "pass" if every limited metric is
    met, "not assessed" when the thresholds file has no limits for this reference.
    """
    v = dict(verdict)
    why = ("not assessed with --reference: the [compare] thresholds are set for the Meyer+23 §5 set-up "
           "(hifi equilibrium + beta = 3 impact); the models are judged against the reference instead")
    v["checks"] = [{**c, "passed": None, "not_assessed_reason": why} for c in verdict["checks"]]
    res = [p for d in section["models"].values() for p in d["passed"].values() if p is not None]
    v["overall"] = "fail" if any(p is False for p in res) else ("pass" if res else "not assessed")
    v["decided_by"] = f"reference {section['code']} {section['name']} ({section['threshold_prefix']}.*)"
    return v


def record_reference(rec, ref: Reference, system) -> None:
    """Log the reference as the model ``reference`` on an open recorder (MCAP ``/reference/*`` topics,
    Rerun ``/reference/*`` and ``/world/reference/*`` entities): both meshes (the hifi system's, body
    frames) and every sample, through the recorders' public API."""
    from fidelity.run import body_meshes

    rec.set_meshes(LABEL, *body_meshes(system))
    tb = reference_table(ref)
    rec.write_batch(LABEL, tb["t_s"], tb)


def reference_energies_J(ref: Reference) -> dict:
    """Energy columns of the reference at t0 (normalisation of the energy figure) [J]."""
    tb = reference_table(ref)
    return {c: float(v[0]) for c, v in tb.items() if c.startswith("energy_")}


def write_reference_figure(out_dir, ref: Reference, tables: Mapping[str, Mapping], section: dict) -> str:
    """``reference.png``: yaw of the reference and the models, then |model - reference| of yaw,
    position and total energy (log scale) with the checks' limits where defined."""
    from fidelity.reference import reference_state_quantities

    from .plots import pyplot, save_figure

    plt = pyplot()

    st = reference_state_quantities(ref)
    c = ref.columns
    td = ref.t / DAY_S
    colors = {0: "tab:blue", 1: "tab:orange"}
    fig, ax = plt.subplots(4, 1, figsize=(8.0, 10.0), sharex=True)
    ax[0].plot(td, c["yaw_deg"], color="k", lw=1.6, label=f"{ref.code} {ref.name}")
    for i, (lab, tb) in enumerate(tables.items()):
        n = min(len(tb["t_s"]), ref.t.size)
        col = colors.get(i, None)
        ax[0].plot(td[:n], np.degrees(np.asarray(tb["yaw_rad"][:n])), color=col, lw=0.7, ls="--", label=lab)
        dy = np.abs(np.mod(np.asarray(tb["yaw_rad"][:n]) - np.radians(c["yaw_deg"][:n]) + math.pi, 2 * math.pi) - math.pi)
        R = np.column_stack([tb["rx_m"][:n], tb["ry_m"][:n], tb["rz_m"][:n]])
        dp = np.linalg.norm(R - st["R_N"][:n], axis=1)
        dE = np.abs(np.asarray(tb["energy_total_J"][:n]) - c["E_J"][:n]) / abs(c["E_J"][0])
        for a_, y, key in ((ax[1], dy, "yaw_rad"), (ax[2], dp, "position_m"), (ax[3], dE, "energy_total")):
            ok = np.arange(n) > 0  # t = 0 is the common state (difference 0: off a log axis)
            a_.semilogy(td[:n][ok], np.maximum(y[ok], 1e-18), color=col, lw=0.7, label=lab)
            L = section["models"][lab]["limits"].get(key)
            if L is not None:
                a_.axhline(L, color=col, ls=":", lw=1.0, label=f"{lab} limit {L:.2g}")
    ax[0].set_ylabel("θ3 (yaw) [deg]")
    ax[1].set_ylabel("|Δθ3| [rad]")
    ax[2].set_ylabel("|ΔR| [m]")
    ax[3].set_ylabel("|ΔE_total| / |E_total(0)|")
    ax[3].set_xlabel("time [d]")
    for a_ in ax:
        a_.grid(alpha=0.3, which="both")
        a_.legend(fontsize=7, loc="best")
    fig.suptitle(f"Models vs the external reference {ref.code} '{ref.name}' (order {ref.order}) at its sample times",
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, Path(out_dir) / "reference.png", dpi=110)


def _f(x, spec=".3g") -> str:
    return fmt_number(x, spec)


def markdown_section(sec: dict) -> str:
    """The report.md section of a reference comparison."""
    L = [f"## External reference: {sec['code']} `{sec['name']}`", ""]
    L.append(f"Both models start from the reference's t = 0 state (hifi at its expansion order {sec['order']}) and "
             f"are compared with it at its {sec['n_samples']} sample times over {sec['duration_s'] / DAY_S:.6g} d "
             f"(`{Path(sec['file']).name}`). Values: max over the samples of |model − reference| (angles wrapped; "
             "separation, a, e and position of the reference's integrated state); energy relative to |E_total(0)|.")
    L.append("")
    labs = list(sec["models"])
    L.append("| metric | unit | " + " | ".join(f"{lab} | limit | result" for lab in labs) + " |")
    L.append("|---|---|" + "---|---|---|" * len(labs))
    for m in METRICS + REL_METRICS:
        cells = []
        for lab in labs:
            d = sec["models"][lab]
            v = d["max_abs_diff"].get(m) if m in METRICS else d["max_rel_diff"].get(m)
            p = d["passed"][m]
            cells.append(f"{_f(v)} | {_f(d['limits'][m], '.2g')} | "
                         f"{ {True: 'pass', False: '**FAIL**', None: '–'}[p]}")
        L.append(f"| {m} | {_UNITS[m]} | " + " | ".join(cells) + " |")
    L.append("")
    c = sec["consistency"]
    L.append("Consistency at identical states (our diagnostics of the reference's own samples, before any "
             f"integration): Euler angles within {max(c['roll_rad_max_abs'], c['pitch_rad_max_abs'], c['yaw_rad_max_abs']):.2g} rad; "
             f"mutual potential max |ΔU|/|U(0)| = {c['potential_max_rel_diff']:.2g}; rotational energies "
             f"{c['T_A_max_rel_diff']:.2g} (primary), {c['T_B_max_rel_diff']:.2g} (secondary). The file's own "
             f"a_m column differs from the elements of its integrated state by up to {c['a_m_column_vs_state_max_abs']:.2g} m "
             "(non-orthonormal C_AN in rN = C_AN rA).")
    L.append("")
    if any(d["limits"][m] is not None for d in sec["models"].values() for m in METRICS + REL_METRICS):
        L.append(f"Limits: `fidelity/thresholds.toml` entries `{sec['threshold_prefix']}.<model>.<metric>` (set from "
                 "the reference's stated accuracy before the comparison was run; reasons there).")
    else:
        L.append(f"No limits: `fidelity/thresholds.toml` has no entries `{sec['threshold_prefix']}.*` for this reference.")
    L.append("")
    L.append("![reference](reference.png)")
    L.append("")
    return "\n".join(L)
