"""Polyhedral and ellipsoidal shape models of homogeneous bodies (leaf package: numpy, scipy, numba,
trimesh only).

* :mod:`polyhedra.integrals` — inertia integrals ``T[l,m,n] = ∫ x^l y^m z^n dm`` (note §D.1-§D.4).
* :mod:`polyhedra.mesh` — :class:`Polyhedron`, loading (OBJ/PLY/STL), validation, principal frame.
* :mod:`polyhedra.shapes` — ellipsoid meshes, the generated Didymos-like primary, default primary.
* :mod:`polyhedra.gravity` — exact polyhedron (Werner & Scheeres 1997) and ellipsoid potentials.
"""

from . import gravity, integrals, mesh, shapes
from .gravity import *  # noqa: F401,F403 - each submodule's __all__ is the package's public API
from .integrals import *  # noqa: F401,F403
from .mesh import *  # noqa: F401,F403
from .shapes import *  # noqa: F401,F403

__all__ = integrals.__all__ + mesh.__all__ + shapes.__all__ + gravity.__all__
