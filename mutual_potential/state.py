"""The one state-vector layout shared by every model and integrator (DESIGN.md "The one state vector").

| slice | name | meaning                                                   | frame  | unit  |
|-------|------|-----------------------------------------------------------|--------|-------|
| 0:3   | R    | secondary's centre of mass relative to the primary's      | N      | m     |
| 3:6   | V    | inertial relative velocity dR/dt                           | N      | m/s   |
| 6:10  | QA   | attitude quaternion of the primary (A body -> N), (w,x,y,z)| -      | -     |
| 10:13 | WA   | primary angular velocity                                   | A body | rad/s |
| 13:17 | QB   | attitude quaternion of the secondary (B body -> N)         | -      | -     |
| 17:20 | WB   | secondary angular velocity                                 | B body | rad/s |

Kernels use the integer offsets ``I_R`` ... ``I_WB`` (numba-friendly globals); Python code uses the
slices ``R`` ... ``WB``.
"""
from __future__ import annotations

import numpy as np

N_STATE = 20

I_R, I_V, I_QA, I_WA, I_QB, I_WB = 0, 3, 6, 10, 13, 17

R = slice(0, 3)
V = slice(3, 6)
QA = slice(6, 10)
WA = slice(10, 13)
QB = slice(13, 17)
WB = slice(17, 20)

SLICES = {"R": R, "V": V, "QA": QA, "WA": WA, "QB": QB, "WB": WB}


class StateError(ValueError):
    """Raised for a malformed state vector or part."""


def _vec(name: str, x, n: int) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.shape != (n,):
        raise StateError(f"state part {name!r} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise StateError(f"state part {name!r} must be finite, got {a}")
    return a


def pack_state(R, V, QA=(1.0, 0.0, 0.0, 0.0), WA=(0.0, 0.0, 0.0),
               QB=(1.0, 0.0, 0.0, 0.0), WB=(0.0, 0.0, 0.0), normalise: bool = True) -> np.ndarray:
    """Assemble a (20,) float64 state from its parts.

    Parameters
    ----------
    R, V : array_like (3,)
        Relative position [m] and inertial relative velocity [m/s] of B w.r.t. A, N frame.
    QA, QB : array_like (4,)
        Scalar-first unit quaternions (body -> N). Normalised when ``normalise`` (default).
    WA, WB : array_like (3,)
        Angular velocities in the respective body frames [rad/s].
    """
    y = np.empty(N_STATE)
    y[R_] = _vec("R", R, 3)
    y[V_] = _vec("V", V, 3)
    qa = _vec("QA", QA, 4)
    qb = _vec("QB", QB, 4)
    for name, q in (("QA", qa), ("QB", qb)):
        nq = np.linalg.norm(q)
        if nq == 0.0:
            raise StateError(f"state part {name!r} is a zero quaternion")
        if normalise:
            q /= nq
    y[QA_] = qa
    y[WA_] = _vec("WA", WA, 3)
    y[QB_] = qb
    y[WB_] = _vec("WB", WB, 3)
    return y


# module-level aliases so pack_state's local names do not shadow the public slices
R_, V_, QA_, WA_, QB_, WB_ = R, V, QA, WA, QB, WB


def check_state(y) -> np.ndarray:
    """Validate a (20,) state (finite, non-zero quaternions) and return it as float64."""
    a = np.asarray(y, dtype=np.float64)
    if a.shape != (N_STATE,):
        raise StateError(f"state must have shape ({N_STATE},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise StateError("state must be finite")
    for name, s in (("QA", QA_), ("QB", QB_)):
        if np.linalg.norm(a[s]) == 0.0:
            raise StateError(f"state part {name!r} is a zero quaternion")
    return a
