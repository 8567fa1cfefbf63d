"""Exact restart: chunked integration and checkpoint resume, bit for bit.

Registered by :mod:`fidelity.checks.catalogue` (systems, normalisations and bounds: its docstring and
``fidelity/thresholds.toml``)."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from fidelity.checks.core import register_check
from fidelity.checks._systems import (
    R_A, _sphere_primary, _poly_primary, _system, _model, _kicked, _bit_differences, _grid, _mesh_file,
    _scenario,
)


def _chunked_vs_continuous(model, y0, t, cuts):
    """Samples of one integrate_chunk call vs the same samples in pieces (state carried over):
    number of entries (samples and final integrator state) that are not bit-identical."""
    from mutual_potential import integrate as it

    st0 = it.initial_state(model, y0)
    whole = it.integrate_chunk(model, st0, t)
    st = it.initial_state(model, y0)
    pieces = []
    for a, b in zip((0,) + tuple(cuts), tuple(cuts) + (t.size,)):
        r = it.integrate_chunk(model, st, t[a:b])
        if r.status != 0:
            raise RuntimeError(r.message)
        pieces.append(r.Y)
        st = r.state
    Y = np.concatenate(pieces)
    nd = _bit_differences(whole.Y, Y) + _bit_differences(whole.state.y, st.y)
    nd += float(whole.state.t != st.t) + float(whole.state.naccept != st.naccept)
    return nd, f"{t.size} samples in {len(cuts) + 1} pieces, {st.naccept} steps"


_CUTS = (1, 2, 17, 100, 101, 250)      # includes 1-sample pieces and cuts inside one step


@register_check("restart.chunked.simple", "ci",
                "simple model with tides and NPA, beta=3, 5 d: samples in 7 uneven pieces vs one call, "
                "entries not bit-identical")
def _r_chunk_simple(ctx):
    m = _model("simple", _system(_sphere_primary(), tides=True, npa=True))
    return _chunked_vs_continuous(m, _kicked(m.system, "simple"), _grid(5.0, 361), _CUTS)


@register_check("restart.chunked.hifi", "ci",
                "hifi order 4, generated polyhedral primary, tides and NPA, beta=3, 5 d: samples in 7 uneven "
                "pieces vs one call, entries not bit-identical")
def _r_chunk_hifi(ctx):
    m = _model("hifi", _system(_poly_primary(ctx, "generated"), tides=True, npa=True, order=4))
    return _chunked_vs_continuous(m, _kicked(m.system, "hifi"), _grid(5.0, 361), _CUTS)


def _resume_vs_continuous(sc, model: str):
    """run_scenario stopped after its 2nd chunk (RunStopped) + resume_run vs one uninterrupted run:
    table entries that are not bit-identical."""
    from fidelity.run import RunStopped, resume_run, run_scenario

    def stop(info):
        if info.index == 1:
            raise RunStopped("fidelity check: stop after chunk 1")

    with tempfile.TemporaryDirectory(prefix="fidelity-check-resume-") as tmp:
        out = Path(tmp) / "run"
        cut = run_scenario(sc, model=model, out_dir=out, callback=stop)
        if cut.status != "stopped":
            raise RuntimeError(f"the interrupted run did not stop: {cut.status}")
        res = resume_run(out)
        if res.status != "completed":
            raise RuntimeError(f"resumed run: {res.status} ({res.message})")
        ref = run_scenario(sc, model=model)
        nd = 0.0
        for col, v in ref.table.items():
            nd += _bit_differences(v, res.table[col]) if col in res.table else math.inf
        n = ref.table["t_s"].size
    return nd, f"{len(ref.table)} columns x {n} samples, {sc.run.chunk_samples} samples per chunk"


@register_check("restart.resume.simple", "ci",
                "fidelity.run: simple model with tides and NPA, beta=3, 2 d, stopped after chunk 2 and resumed from "
                "its checkpoint vs an uninterrupted run: output entries not bit-identical")
def _r_resume_simple(ctx):
    sc = _scenario({"shape": "sphere", "radius_m": R_A}, days=2.0, cadence=1800.0, chunk=16)
    return _resume_vs_continuous(sc, "simple")


@register_check("restart.resume.hifi", "ci",
                "fidelity.run: hifi order 4, generated polyhedral primary (mesh file), tides and NPA, beta=3, 2 d, "
                "stopped after chunk 2 and resumed vs uninterrupted: output entries not bit-identical")
def _r_resume_hifi(ctx):
    sc = _scenario({"shape": "polyhedron", "mesh": _mesh_file(ctx, "generated")}, days=2.0, cadence=1800.0,
                   chunk=16)
    return _resume_vs_continuous(sc, "hifi")


@register_check("restart.resume.hifi_radar", "full",
                "the same with the radar shape (mesh file ../shared/data/didymos/didymos_primary.obj)")
def _r_resume_hifi_radar(ctx):
    sc = _scenario({"shape": "polyhedron", "mesh": _mesh_file(ctx, "radar")}, days=2.0, cadence=1800.0,
                   chunk=16)
    return _resume_vs_continuous(sc, "hifi")
