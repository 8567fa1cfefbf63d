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
``[n_1, p_1 (n_1 values), n_2, p_2, ...]``; :func:`effects_sum` walks it with the offsets.

**Chains**: :data:`BUILTIN_KERNELS` is the chain of the built-in effects (the compiled mirror of
``mutual_potential.effects.BUILTIN_EFFECTS``, which checks at import that the two agree). The cached
right-hand sides reference it as a module global, so numba caches them (a tuple closed over by a
function, or a dispatcher in a signature, is not cached: kernels/simple_driver.py). A model built
with an effect registered from outside the package gets uncached closures over a longer chain
(mutual_potential/effects/chain.py).
"""
import math
import warnings

import numpy as np
from numba import literal_unroll, njit
from numba.core.errors import NumbaExperimentalFeatureWarning

from . import npa as _npa
from . import tides as _tides
from .frames import dcm_from_quat_s, mv_s

# Iterating a tuple of dispatchers uses numba's first-class function types, which numba flags as
# experimental on every compilation. The use here is the documented literal_unroll over a
# heterogeneous tuple (each kernel keeps its own type), verified by the tests of both models; the
# warning carries no information for a user of this package, so it is silenced for that message only.
warnings.filterwarnings("ignore", message=".*First-class function type feature is experimental.*",
                        category=NumbaExperimentalFeatureWarning)

#: Compiled kernels of the built-in effects, in mutual_potential.effects.BUILTIN_EFFECTS order.
BUILTIN_KERNELS = (_tides.tide_effect, _npa.npa_effect)
#: Number of values the chain returns (effects_sum).
N_CHAIN_OUT = 13


_ZERO13 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(cache=True, inline="always")
def _add13(a, r):
    """Element-wise sum of two 13-tuples (the accumulated and one effect's outputs)."""
    return (a[0] + r[0], a[1] + r[1], a[2] + r[2], a[3] + r[3], a[4] + r[4], a[5] + r[5], a[6] + r[6],
            a[7] + r[7], a[8] + r[8], a[9] + r[9], a[10] + r[10], a[11] + r[11], a[12] + r[12])


def make_effects_sum(chain):
    """The compiled sum of every kernel of ``chain`` (module docstring protocol) over the packed
    array ``ep``: ``esum(ep, rx, ..., m) -> (GA_C, GB_C, GB_body, acc_C, P)`` (inline="always").

    The sums start at 0.0 and add the effects in chain order, so a single active effect's terms
    pass through exactly (0.0 + x = x). The chain is a constant of the function (literal_unroll over
    a tuple of dispatchers: each kernel keeps its own type and is called directly)."""

    @njit(inline="always")
    def esum(ep, rx, ry, rz, vx, vy, vz, wax, way, waz, wbx, wby, wbz, wbbx, wbby, wbbz, RB,
             IB1, IB2, IB3, m):
        acc = _ZERO13
        o = 0
        for k in literal_unroll(chain):
            acc = _add13(acc, k(ep, o + 1, rx, ry, rz, vx, vy, vz, wax, way, waz, wbx, wby, wbz,
                                wbbx, wbby, wbbz, RB, IB1, IB2, IB3, m))
            o += int(ep[o]) + 1
        return acc

    return esum


def make_power_rows(chain):
    """``rows(ep, Y, IB, m) -> (n, len(chain))``: the power ``dE/dt`` [W] of every effect of
    ``chain`` at each sample row ``Y[k]`` (common state, mutual_potential/state.py), vectors passed
    in N (C = N, quaternions normalised); IB (3,) the secondary's principal moments [kg m^2], m the
    reduced mass [kg]."""
    ncol = len(chain)

    @njit(inline="always")
    def rows(ep, Y, IB, m):
        out = np.zeros((Y.shape[0], ncol))
        for k in range(Y.shape[0]):
            y = Y[k]
            na = 1.0 / math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
            nb = 1.0 / math.sqrt(y[13] * y[13] + y[14] * y[14] + y[15] * y[15] + y[16] * y[16])
            RA = dcm_from_quat_s(y[6] * na, y[7] * na, y[8] * na, y[9] * na)
            RB = dcm_from_quat_s(y[13] * nb, y[14] * nb, y[15] * nb, y[16] * nb)
            wax, way, waz = mv_s(RA, y[10], y[11], y[12])
            wbx, wby, wbz = mv_s(RB, y[17], y[18], y[19])
            o = 0
            j = 0
            for kern in literal_unroll(chain):
                n = int(ep[o])
                r = kern(ep, o + 1, y[0], y[1], y[2], y[3], y[4], y[5], wax, way, waz, wbx, wby, wbz,
                         y[17], y[18], y[19], RB, IB[0], IB[1], IB[2], m)
                out[k, j] = r[12]
                o += n + 1
                j += 1
        return out

    return rows


#: The sum over the built-in effects (inlined into the cached right-hand sides).
builtin_sum = make_effects_sum(BUILTIN_KERNELS)
_builtin_rows = make_power_rows(BUILTIN_KERNELS)


@njit(cache=True)
def builtin_power_rows(ep, Y, IB, m):
    """Power [W] of the built-in effects at every sample, (n, len(BUILTIN_KERNELS)) (cached)."""
    return _builtin_rows(ep, Y, IB, m)
