"""summary.json of a run: resolved inputs, provenance, statistics (fidelity.run writes it).

Keys (DESIGN.md "Output contract", README "summary.json"): ``status``, ``stop_reason``,
``integrator_status``, ``model``, ``scenario`` (name, description, source, fingerprint, inputs),
``resolved`` (:func:`resolved`: G, mu, bodies, dissipation, model options, integrator, separation,
epoch, impact, density fit, primary shape source, initial states and their osculating elements),
``run`` (duration, cadence, samples, chunks, wall time, output mode, envelope windows, epoch),
``counters`` (nfev, naccept, nreject), ``conservation`` (fidelity.runstats.RunStats), ``final``,
``provenance`` (package version, git hash, library versions, platform) and ``files``.
"""

from __future__ import annotations

import dataclasses
import platform
import subprocess
from pathlib import Path

import numpy as np

from fidelity import __version__
from fidelity.setup import Setup, osculating_elements

__all__ = ["git_hash", "provenance", "resolved", "build_summary"]


# --------------------------------------------------------------------------------------------
# Provenance
# --------------------------------------------------------------------------------------------


def git_hash() -> str | None:
    """HEAD commit of the source tree this package runs from, or None (installed copy, no git)."""
    here = Path(__file__).resolve().parent.parent
    if not (here / ".git").exists():
        return None
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def provenance() -> dict:
    import numba
    import scipy

    return {"package": "binary-dissipation-harness", "version": __version__, "git_hash": git_hash(),
            "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "numba": numba.__version__, "platform": platform.platform()}


# --------------------------------------------------------------------------------------------
# Summary pieces
# --------------------------------------------------------------------------------------------


def _body_dict(b) -> dict:
    return {"kind": b.kind, "mass_kg": b.mass, "density_kg_m3": b.density, "inertia_kg_m2": list(b.inertia),
            "radius_eq_m": b.radius_eq, "semiaxes_m": list(b.semiaxes) if b.semiaxes is not None else None,
            "shape_parameter": b.shape_parameter, "max_extent_m": b.max_extent,
            "mesh": getattr(b.polyhedron, "source", None) if b.polyhedron is not None else None}


def _utc_of(epoch: str | None, t_s: float) -> str | None:
    """ISO UTC time of ``t_s`` after ``run.epoch`` (None without an epoch; fidelity.epoch)."""
    if epoch is None:
        return None
    from fidelity.epoch import to_iso

    return to_iso(epoch, t_s)


def _state_dict(y) -> dict:
    from mutual_potential.state import SLICES

    return {name: [float(v) for v in y[s]] for name, s in SLICES.items()}


def _shape_source(sc, sy) -> str:
    """Where the primary's shape came from: the mesh actually used (radar file or generated shape),
    or the analytic shape."""
    if sy.primary.polyhedron is not None:
        return str(getattr(sy.primary.polyhedron, "source", sc.primary.mesh))
    if sc.primary.shape == "polyhedron":
        from fidelity.setup import make_body

        return str(getattr(make_body(sc.primary, "primary").polyhedron, "source", sc.primary.mesh))
    return sc.primary.shape


def resolved(setup: Setup, model) -> dict:
    sc, sy = setup.scenario, setup.system
    out = {
        "G": sy.G,
        "mu_m3_s2": sy.mu,
        "reduced_mass_kg": sy.reduced_mass,
        "primary": _body_dict(sy.primary),
        "secondary": _body_dict(sy.secondary),
        "tides": dataclasses.asdict(sy.tides),
        "npa": dataclasses.asdict(sy.npa),
        "order": sy.order,
        "model_options": dict(model.options),
        "integrator": dataclasses.asdict(sc.integrator),
        "separation_m": sc.run.separation_m if setup.separation_m is None else setup.separation_m,
        "epoch_utc": sc.run.epoch,  # calendar time of t = 0 (run.epoch, fidelity.epoch), or None
        "secondary_before_impact": None if setup.secondary_before is None else _body_dict(setup.secondary_before),
        "primary_period_s": sc.run.primary_period_h * 3600.0,
        "synchronous_rate_rad_s": setup.sync_rate,
        "density_fit": None if setup.density_fit is None else {
            "method": setup.density_fit.method, "density_kg_m3": setup.density_fit.density,
            "target_period_s": setup.density_fit.target_period_s,
            "history": [list(h) for h in setup.density_fit.history]},
        "primary_shape_source": _shape_source(sc, sy),
        "primary_approximation": setup.primary_approximation,
        "initial_state_pre_impact": _state_dict(setup.y_pre_impact),
        "initial_state": _state_dict(setup.y0),
        "osculating_pre_impact": osculating_elements(setup.y_pre_impact, sy.mu),
        "osculating_initial": osculating_elements(setup.y0, sy.mu),
        "impact": None,
    }
    if setup.impact is not None:
        im = setup.impact
        out["impact"] = {"beta": im.beta, "formula": im.formula, "dv_N_m_s": list(im.dv_N),
                         "dv_rth_m_s": list(im.dv_rth), "dv_magnitude_m_s": im.magnitude,
                         "u_N_m_s": list(im.u_N), "n_N": list(im.n_N),
                         "impact": dataclasses.asdict(sc.impact)}
    return out


def build_summary(setup: Setup, model, *, status: str, message: str, istatus: int, state, stats, envelope: dict,
                  chunks_done: int, n_chunks: int, wall: float, times: np.ndarray) -> dict:
    """The summary.json dict (module docstring; ``files`` None: the caller fills it in).

    ``stats``: fidelity.runstats.RunStats of every sample; ``envelope``: the envelope table;
    ``times``: the planned sample times (fidelity.run.sample_times); ``state``: final integrator state.
    """
    sc = setup.scenario
    dissipative = bool(setup.system.tides.enabled or setup.system.npa.enabled)
    conservation = stats.conservation()
    conservation["dissipation_on"] = dissipative
    conservation["note"] = ("dissipation on: energy change includes the physical dissipation; H is conserved "
                            "by the tidal and NPA torques" if dissipative else
                            "conservative run: both are integration errors")
    tb = stats.tidal_bookkeeping()
    if tb is not None:
        conservation["tidal_bookkeeping"] = tb
    return {
        "status": status,
        "stop_reason": message,
        "integrator_status": istatus,
        "model": setup.model_name,
        "scenario": {"name": sc.name, "description": sc.description, "source": sc.source,
                     "fingerprint": sc.fingerprint(), "inputs": sc.to_dict()},
        "resolved": resolved(setup, model),
        "run": {"duration_s": float(times[-1]), "output_cadence_s": sc.run.output_cadence_s,
                "n_samples_planned": int(times.size), "n_samples": int(stats.n),
                "chunk_samples": sc.run.chunk_samples, "n_chunks": n_chunks, "chunks_done": int(chunks_done),
                "integration_time_s": float(state.t), "wall_time_s": wall, "output": sc.run.output,
                "envelope_window_s": sc.run.envelope_window_s, "n_envelope_windows": int(envelope["t_start_s"].size),
                "epoch_utc": sc.run.epoch, "end_utc": _utc_of(sc.run.epoch, stats.last["t_s"] if stats.n else 0.0)},
        "counters": {"nfev": int(state.nfev), "naccept": int(state.naccept), "nreject": int(state.nreject)},
        "conservation": conservation,
        "final": stats.final_metrics(),
        "provenance": provenance(),
        "files": None,
    }
