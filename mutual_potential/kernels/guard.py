"""The stop test every model's guard applies after each accepted step (kernels.dop853, kernels.lgvi).

Status codes (integrate.py reports them): 0 ok, 2 non-finite state; the separation limit's code is the
model's (simple: 10 = collision, ``|R| <= R_A + largest semiaxis of B``; hifi: 11 = the mutual
potential's convergence limit ``|R| <= r_A + r_B``, kernels/hifi_rhs.py).
"""
import math

from numba import njit

GUARD_OK = 0
GUARD_NONFINITE = 2


@njit(cache=True, inline="always")
def separation_guard_s(y, r_limit, code):
    """``GUARD_NONFINITE`` if any component of ``y`` is not finite, else ``code`` if the separation
    ``|y[0:3]|`` [m] (R in any frame: the norm is frame-free) is ``<= r_limit`` [m], else ``GUARD_OK``."""
    for i in range(y.size):
        if not math.isfinite(y[i]):
            return GUARD_NONFINITE
    r = math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2])
    if r <= r_limit:
        return code
    return GUARD_OK
