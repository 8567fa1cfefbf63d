"""The chain of dissipation effects: every registered effect's compiled kernel summed in one place
(DESIGN.md "Adding an effect"; the effects themselves: mutual_potential/effects).

**Kernel protocol** (one signature for every effect)::

    kernel(ep, o, rx, ry, rz, vx, vy, vz, wAx, wAy, wAz, wBx, wBy, wBz, wbx, wby, wbz, RB,
           IB1, IB2, IB3, m)
      -> (GAx, GAy, GAz, GBx, GBy, GBz, Gbx, Gby, Gbz, ax, ay, az, P)

Inputs: ``ep`` the model's packed effect array and ``o`` the offset of this effect's parameters in
it; ``R`` [m], ``V`` [m/s] (inertial relative velocity), ``wA``, ``wB`` [rad/s] in a common frame C
(N for the inertial form, B for the secondary-frame form of the simple model; an effect written in
vectors only is frame-covariant, note §B.2); ``wb`` [rad/s] the secondary's spin in B body
components, ``RB`` the B -> C DCM (row-major 9-tuple), ``IB*`` the secondary's principal moments
[kg m^2], ``m`` the reduced mass [kg]. Outputs: torque on A in C, torque on B in C, torque on B in B
body components [N m], orbit acceleration (added to dV/dt) in C [m s^-2], and the effect's power
``P = dE/dt`` [W] (``Gamma_A . wA + (Gamma_B + RB Gamma_b) . wB + m a . V``).

**Packing**: ``ep`` holds the effects' parameter blocks in chain order, each prefixed by its length:
``[n_1, p_1 (n_1 values), n_2, p_2, ...]``; every effect has a fixed number of parameters
(``Effect.n_params``), so the offsets are constants of the compiled sum.

**Chains**: :func:`make_effects_sum` compiles the sum over a tuple of kernels, one direct call per
kernel (generated code), so numba inlines the kernels. :data:`BUILTIN_KERNELS` is the chain of the
built-in effects (from :data:`BUILTIN`, the one registration line of a built-in effect;
``mutual_potential.effects.BUILTIN_EFFECTS`` is derived from it) and :data:`builtin_sum` its sum: the cached right-hand sides pass it as a module
attribute and are cached on disk. A model built with an effect registered from outside the package
gets uncached closures over the longer chain (mutual_potential/effects/chain.py).
"""
import math

import numpy as np
from numba import njit

from . import npa as _npa
from . import tides as _tides
from .frames import dcm_from_quat_s, mv_s

#: THE registration of the built-in effects, in chain order: (compiled kernel, number of parameters).
#: A built-in effect is one line here plus its module in mutual_potential/effects/ (found there by
#: its kernel: mutual_potential.effects.BUILTIN_EFFECTS is derived from this tuple). It lives in
#: kernels/ because the cached right-hand sides inline the sum over it, and kernels import only kernels.
BUILTIN = ((_tides.tide_effect, _tides.N_TIDE_PARAMS), (_npa.npa_effect, _npa.N_NPA_PARAMS))
#: The compiled kernels of :data:`BUILTIN`, and their numbers of parameters (Effect.n_params).
BUILTIN_KERNELS = tuple(k for k, _ in BUILTIN)
BUILTIN_SIZES = tuple(n for _, n in BUILTIN)


_ZERO13 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(cache=True, inline="always")
def _add13(a, r):
    """Element-wise sum of two 13-tuples (the accumulated and one effect's outputs)."""
    return (a[0] + r[0], a[1] + r[1], a[2] + r[2], a[3] + r[3], a[4] + r[4], a[5] + r[5], a[6] + r[6],
            a[7] + r[7], a[8] + r[8], a[9] + r[9], a[10] + r[10], a[11] + r[11], a[12] + r[12])


_ARGS = "rx, ry, rz, vx, vy, vz, wax, way, waz, wbx, wby, wbz, wbbx, wbby, wbbz, RB, IB1, IB2, IB3, m"


def _offsets(sizes):
    """Offsets of the parameter blocks of kernels with ``sizes`` parameters in the packed array."""
    out, o = [], 0
    for n in sizes:
        out.append(o + 1)
        o += int(n) + 1
    return out


def _generate(name, head, body_lines, chain, tail):
    """Compile generated source (one direct call per kernel, ``K0``, ``K1``, ... bound as globals)."""
    env = {"_ZERO13": _ZERO13, "_add13": _add13, "np": np, "math": math, "dcm_from_quat_s": dcm_from_quat_s,
           "mv_s": mv_s}
    env.update({f"K{i}": k for i, k in enumerate(chain)})
    src = "\n".join([head] + body_lines + tail)
    exec(compile(src, f"<{name} of {len(chain)} effect kernels>", "exec"), env)
    return njit(inline="always")(env[name])


def make_effects_sum(chain, sizes):
    """The compiled sum of every kernel of ``chain`` (module docstring protocol; ``sizes``: their
    numbers of parameters) over the packed array ``ep``:
    ``esum(ep, rx, ..., m) -> (GA_C, GB_C, GB_body, acc_C, P)`` (inline="always").

    The sums start at 0.0 and add the effects in chain order, so a single active effect's terms pass
    through exactly (0.0 + x = x). Generated with one direct call per kernel at a constant offset:
    numba inlines direct calls of ``inline="always"`` kernels (a call through a literal_unroll loop
    variable stays a call), and constant offsets let the compiler fold the parameter addresses
    (measured on the simple model's right-hand side: dynamic offsets +15 ns of ~100 ns)."""
    body = ["    acc = _ZERO13"]
    body += [f"    acc = _add13(acc, K{i}(ep, {o}, {_ARGS}))" for i, o in enumerate(_offsets(sizes))]
    return _generate("esum", f"def esum(ep, {_ARGS}):", body, chain, ["    return acc"])


def make_power_rows(chain, sizes):
    """``rows(ep, Y, IB, m) -> (n, len(chain))``: the power ``dE/dt`` [W] of every effect of ``chain``
    at each sample row ``Y[k]`` (common state, mutual_potential/state.py), vectors passed in N
    (C = N, quaternions normalised); IB (3,) the secondary's principal moments [kg m^2], m the
    reduced mass [kg]. Generated like :func:`make_effects_sum`."""
    body = [f"    out = np.zeros((Y.shape[0], {len(chain)}))",
            "    for k in range(Y.shape[0]):",
            "        y = Y[k]",
            "        na = 1.0 / math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])",
            "        nb = 1.0 / math.sqrt(y[13] * y[13] + y[14] * y[14] + y[15] * y[15] + y[16] * y[16])",
            "        RA = dcm_from_quat_s(y[6] * na, y[7] * na, y[8] * na, y[9] * na)",
            "        RB = dcm_from_quat_s(y[13] * nb, y[14] * nb, y[15] * nb, y[16] * nb)",
            "        wax, way, waz = mv_s(RA, y[10], y[11], y[12])",
            "        wbx, wby, wbz = mv_s(RB, y[17], y[18], y[19])"]
    body += [f"        out[k, {i}] = K{i}(ep, {o}, y[0], y[1], y[2], y[3], y[4], y[5], wax, way, waz, "
             f"wbx, wby, wbz, y[17], y[18], y[19], RB, IB[0], IB[1], IB[2], m)[12]"
             for i, o in enumerate(_offsets(sizes))]
    return _generate("rows", "def rows(ep, Y, IB, m):", body, chain, ["    return out"])


#: The sum over the built-in effects (inlined into the cached right-hand sides).
builtin_sum = make_effects_sum(BUILTIN_KERNELS, BUILTIN_SIZES)
_builtin_rows = make_power_rows(BUILTIN_KERNELS, BUILTIN_SIZES)


@njit(cache=True, nogil=True)
def builtin_power_rows(ep, Y, IB, m):
    """Power [W] of the built-in effects at every sample, (n, len(BUILTIN_KERNELS)) (cached)."""
    return _builtin_rows(ep, Y, IB, m)
