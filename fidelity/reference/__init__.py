"""External reference trajectories: the format, its reader, its replay and a converter.

Modules: ``format`` (columns, keys, :func:`load_reference` and its validation), ``replay`` (states in
our layout, consistency, :func:`run_reference`, difference metrics), ``convert`` (converter and the
``fidelity reference`` subcommand); everything is importable from here.

A *reference* is a trajectory of the full two-body problem computed by another code (e.g. the
GUBAS RK7(8) runs of ``../shared/data/gubas``), stored as ``NAME.json`` (the exact inputs and the
initial state) plus a data file (``data_file``: CSV, gzipped CSV or Parquet, one row per sample,
columns :data:`REFERENCE_COLUMNS`). The layout is that of the GUBAS files; it is documented in
README.md ("External reference trajectories") so that any code's output can be written in it, and
:func:`convert_trajectory` writes it from a plain trajectory (t, r, v, attitudes, spins).

Frames (the GUBAS README's): N inertial; A the primary's body frame — for a mesh the axes of the
mesh file (GUBAS computes its inertia integrals there), for a sphere/ellipsoid its principal frame;
B the secondary's body frame (x long axis, z short axis). ``C_AN`` maps A components to N, ``C_BA``
B to A (rows ``C_..._ij``). ``r`` is the secondary's centre of mass relative to the primary's,
``v`` its inertial time derivative.

Our models integrate in the bodies' *principal* frames (polyhedra.to_principal_frame: x_file =
rotation @ x_principal + offset), so for a mesh the attitude becomes ``C_AN @ rotation`` and the spin
``rotation^T omega_A`` (:func:`state_from_reference`); the inertia integrals the reference states
(optional) are compared with ours rotated back to the file frame, which catches a frame mix-up
before any integration.

:func:`load_reference` validates everything before any work (missing/unknown keys, wrong column
count or names, non-monotonic or off-grid times, a missing mesh, non-orthonormal matrices, masses or
moments that do not match the bodies, ...) and raises :class:`ReferenceError` (a ``ConfigError``:
exit code 2 on the command line) naming the field. :func:`reference_differences` compares a model's
output table with the reference at the reference's sample times (the metrics of report.json
``reference.models.<model>``).
"""

from fidelity.reference.format import (ANGLE_TOL_RAD, INTEGRALS_TOL, KINEMATIC_RTOL, MASS_RTOL, METRICS,
                                       PLAIN_COLUMNS, REFERENCE_COLUMNS, REL_METRICS, Reference, ReferenceError,
                                       load_reference)
from fidelity.reference.replay import (check_prefix, consistency, reference_differences,
                                       reference_state_quantities, reference_table, run_reference,
                                       shared_gubas_path, state_from_reference)
from fidelity.reference.convert import convert_trajectory, register

__all__ = [
    "REFERENCE_COLUMNS",
    "PLAIN_COLUMNS",
    "METRICS",
    "REL_METRICS",
    "MASS_RTOL",
    "INTEGRALS_TOL",
    "KINEMATIC_RTOL",
    "ANGLE_TOL_RAD",
    "ReferenceError",
    "Reference",
    "load_reference",
    "state_from_reference",
    "reference_table",
    "consistency",
    "reference_differences",
    "reference_state_quantities",
    "run_reference",
    "convert_trajectory",
    "shared_gubas_path",
    "check_prefix",
    "register",
]
