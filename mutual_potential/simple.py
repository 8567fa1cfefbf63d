"""The "simple" model: spherical primary + ellipsoidal secondary (Meyer+23 §3; note §A).

Registered in :mod:`mutual_potential.models` as ``"simple"``::

    m = build_model("simple", system)                                   # inertial form (default)
    m = build_model("simple", system, formulation="secondary-frame")    # the paper's variables

Bodies: a sphere for the primary (its figure is not seen: the primary acts as a point mass) and an
ellipsoid (or sphere) for the secondary, degree-2 mutual potential (MacCullagh). Dissipation: the
shared constant-Q tidal kernel and the NPA effective torque (the same kernels as the hifi model).
Equations: kernels/simple_rhs.py (common 20-element state) and kernels/simple_bframe.py (the
secondary-frame internal form). Compiled drivers: kernels/simple_driver.py and
kernels/bframe_driver.py (module-attribute binding so numba caches them on disk).
"""
from __future__ import annotations

import numpy as np

from .kernels import bframe_driver as _bframe_driver
from .kernels import simple_bframe as _sb
from .kernels import simple_driver as _simple_driver
from .kernels.simple_rhs import (N_SYS_PARAMS, SP_IA, SP_IB, SP_MB, SP_MRED, SP_MUA, SP_RCOLL,
                                 simple_guard, simple_potential, simple_rhs)
from .effects import effect_set
from .effects.chain import bind_rhs, generic_drivers
from .kernels.simple_rhs import simple_rhs_with
from .models import (InternalForm, Model, ModelInfo, SpecError, SystemSpec, _check_sync, _choice, register_model,
                     scalar_args)
from .state import N_STATE

__all__ = ["SIMPLE_FORMULATIONS", "INFO"]

#: What the simple model is (models.ModelInfo): the primary acts as a point mass (its figure is not
#: seen, note §A.3); DOP853 or Adams; two formulations, the secondary-frame one with tidal-band events.
INFO = ModelInfo(name="simple", summary="sphere–ellipsoid (Meyer+23 §3, note §A): point-mass primary, "
                 "degree-2 secondary", uses_primary_figure=False, methods=("dop853", "adams"),
                 formulations=("inertial", "secondary-frame"), event_formulations=("secondary-frame",))
#: Variables method "dop853" integrates the simple model in (option ``formulation``; default first).
SIMPLE_FORMULATIONS = INFO.formulations


@register_model("simple", INFO)
def _build_simple(system: SystemSpec, **options) -> Model:
    """Sphere–ellipsoid model of Meyer+23 §3 (note §A) in the inertial state form of DESIGN.md.

    Options: sync_x_axis ("to-primary" default | "from-primary"), the synchronous-frame x axis used
    for the Euler angles (note §E.6, UNVERIFIED convention); formulation ("inertial" default |
    "secondary-frame"): the variables method "dop853" integrates. "secondary-frame" is the paper's form
    (kernels/simple_bframe.py: position, velocity and both spins in the secondary's frame, plus its
    attitude; ~4x cheaper right-hand side), "inertial" the common 20-element state (kernels/simple_rhs.py).
    Both are the same equations; samples, diagnostics and checkpoints are the common state either way.
    "inertial" stays the default: with "secondary-frame" the ci check
    ``convergence.dense_output.proportionality`` measures 3.60 against its a-priori bound of 2
    (README "Physics choices"), so that form is offered as an option, not the default.
    """
    used, rest = _check_sync(options)
    form = rest.pop("formulation", SIMPLE_FORMULATIONS[0])
    _choice("options.formulation", form, SIMPLE_FORMULATIONS)
    used["formulation"] = form
    if rest:
        raise SpecError(f"unknown option(s) for model 'simple': {sorted(rest)}")
    A, B = system.primary, system.secondary
    if A.kind != "sphere":
        raise SpecError(f"model 'simple' needs a spherical primary, got primary.kind={A.kind!r}")
    if B.kind not in ("ellipsoid", "sphere"):
        raise SpecError(f"model 'simple' needs an ellipsoidal (or spherical) secondary, "
                        f"got secondary.kind={B.kind!r}")
    sp = np.zeros(N_SYS_PARAMS)
    sp[SP_MUA] = system.G * A.mass
    sp[SP_MB] = B.mass
    sp[SP_MRED] = system.reduced_mass
    sp[SP_IA:SP_IA + 3] = A.inertia
    sp[SP_IB:SP_IB + 3] = B.inertia
    sp[SP_RCOLL] = A.radius_eq + B.max_extent
    es = effect_set(system)
    args = (scalar_args(sp), scalar_args(es.params))   # tuples of floats (models.scalar_args: why)
    internal = None
    if form == "secondary-frame":
        if not (A.inertia[0] == A.inertia[1] == A.inertia[2]):
            raise SpecError("formulation 'secondary-frame' needs an isotropic primary (equal moments), "
                            f"got {A.inertia!r}")
        internal = _secondary_frame_form(es)
    if es.builtin:   # cached right-hand side and drivers (kernels/simple_driver.py)
        rhs, chunk, step = simple_rhs, _simple_driver.simple_chunk, _simple_driver.simple_initial_step
    else:            # an effect registered from outside: uncached closures (effects/chain.py)
        rhs, chunk, step = bind_rhs(simple_rhs_with, es.chain, es.sizes), None, None
    return Model(name="simple", rhs=rhs, guard=simple_guard, args=args, system=system,
                 potential_fn=lambda Y: simple_potential(Y, args), effects=es,
                 options=used, chunk_driver=chunk, step_driver=step, internal=internal)


def _secondary_frame_form(es) -> InternalForm:
    """InternalForm of kernels/simple_bframe.py. The primary's attitude QA is constant in the simple
    model; from_internal takes it from the reference common state ``y_ref`` (the state the run
    started from, carried in IntegratorState.y), so it is reproduced bit for bit."""

    def to_internal(y):
        y = np.ascontiguousarray(y, dtype=np.float64)
        z = np.empty(_sb.N_INTERNAL)
        _sb.to_bframe(y, z)
        return z

    def from_internal(Z, y_ref):
        Z = np.ascontiguousarray(np.atleast_2d(Z), dtype=np.float64)
        Y = np.empty((Z.shape[0], N_STATE))
        _sb.from_bframe(Z, np.ascontiguousarray(np.asarray(y_ref, dtype=np.float64)[6:10]), Y)
        return Y

    def scale(sc):
        out = np.empty(_sb.N_INTERNAL)
        _sb.bframe_scale(np.ascontiguousarray(sc, dtype=np.float64), out)
        return out

    if es.builtin:
        rhs, chunk, step = _sb.bframe_rhs, _bframe_driver.bframe_chunk, _bframe_driver.bframe_initial_step
    else:
        rhs = bind_rhs(_sb.bframe_rhs_with, es.chain, es.sizes)
        chunk, step = generic_drivers(rhs, _sb.bframe_guard, _sb.bframe_tide_event, _sb.bframe_cap)
    return InternalForm(name="secondary-frame", n=_sb.N_INTERNAL, rhs=rhs,
                        guard=_sb.bframe_guard, chunk_driver=chunk, step_driver=step, to_internal=to_internal,
                        from_internal=from_internal, scale=scale)
