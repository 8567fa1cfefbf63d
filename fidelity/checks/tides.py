"""Tidal energy identity (note §B.4) and angular momentum of fidelity.run with tides on.

Registered by :mod:`fidelity.checks.catalogue` (systems, normalisations and bounds: its docstring and
``fidelity/thresholds.toml``)."""

from __future__ import annotations


import numpy as np

from fidelity.checks.core import register_check
from fidelity.checks._systems import (
    R_A, _mesh_file, _scenario, _run_completed,
)


def _tidal_run(ctx, model: str, primary_key: str, days: float):
    def run():
        if primary_key == "sphere":
            prim = {"shape": "sphere", "radius_m": R_A}
        else:
            prim = {"shape": "polyhedron", "mesh": _mesh_file(ctx, primary_key)}
        sc = _scenario(prim, days=days, cadence=60.0, chunk=4096, tides=True, npa=False)
        return _run_completed(sc, model)

    return ctx.shared(("tidal", model, primary_key, days), run)


def _tidal_identity(res):
    tb = res.summary["conservation"]["tidal_bookkeeping"]
    return abs(tb["residual_J"]) / abs(tb["tidal_work_J"]), \
        f"tidal work {tb['tidal_work_J']:.6g} J, energy change {tb['energy_change_J']:.6g} J"


def _tidal_H(res):
    from mutual_potential.state import R as _R, V as _V

    t = res.table
    H = np.column_stack([t["Hx"], t["Hy"], t["Hz"]])
    y0 = res.setup.y0
    L = res.setup.system.reduced_mass * np.linalg.norm(np.cross(y0[_R], y0[_V]))
    return float(np.max(np.linalg.norm(H - H[0], axis=1)) / L)


#: (model, primary, days, description of the energy-identity check, of the angular-momentum check)
_RUNS = (
    ("simple", "sphere", 10.0,
     "fidelity.run, simple model, tides on (NPA off), beta=3, 10 d at a 60-s cadence: |E(T) - E(0) - "
     "int P_tide dt| / |int P_tide dt| (summary tidal bookkeeping)",
     "same run: angular-momentum error (tidal torques cancel exactly)"),
    ("hifi", "generated", 5.0,
     "fidelity.run, hifi order 4, generated polyhedral primary, tides on (NPA off), beta=3, 5 d at a "
     "60-s cadence: |E(T) - E(0) - int P_tide dt| / |int P_tide dt|",
     "same run: angular-momentum error"),
)


def _register(model, primary_key, days, what_identity, what_angmom):
    @register_check(f"tides.energy_identity.{model}", "ci", what_identity)
    def _identity(ctx):
        return _tidal_identity(_tidal_run(ctx, model, primary_key, days))

    @register_check(f"tides.angmom.{model}", "ci", what_angmom)
    def _angmom(ctx):
        return _tidal_H(_tidal_run(ctx, model, primary_key, days))


for _run in _RUNS:
    _register(*_run)
