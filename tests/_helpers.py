"""Helpers shared by several test modules (imported as ``from _helpers import ...``: pytest puts
this directory on sys.path)."""

import numpy as np


def random_rotation(seed):
    """A random proper rotation matrix (det +1) from the QR decomposition of a Gaussian matrix
    (signs fixed so that the distribution is uniform, Haar), reproducible from ``seed``."""
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q
