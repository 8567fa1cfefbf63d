"""The fused gravity kernel (mutual_potential.fused / kernels.mutual_fused) against the general path.

The fused tables are exact rearrangements of the truncated series (exact-zero pruning, folding of
T_A, pure-B terms in B's frame, sparse rotation), so potential, force and both torques must agree
with the general merged table (mutual_potential.expansion, which tests/test_mutual_potential.py
checks against finite differences and exact potentials) to rounding, for every kind of body pair.

Tolerances: the two paths sum up to ~10^3 (order 6) terms of mixed sign in different orders, so
relative rounding differences of ~1e-15..1e-14 are expected (measured <= 4e-14 for V, dV/dR, M_B);
1e-13 leaves head-room without admitting any wrong term (a single dropped or mis-signed term of the
smallest degree kept, degree N, is >= ~1e-9 of the total at these separations). The torque on A is
formed in both paths as ``R x dV/dR - M_B``, a difference of vectors of size ``|R| |dV/dR|``, so its
rounding floor is ~1e-16 of that size: it is compared at 1e-13 of ``|R| |dV/dR|``.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mutual_potential import bodies
from mutual_potential.expansion import MutualGravity
from mutual_potential.fused import build_fused_tables
from polyhedra import shapes
from polyhedra.mesh import from_arrays, to_principal_frame

G = 6.674e-11
RHO = 2200.0
REL = 1e-13


def _primary():
    return bodies.polyhedron_body(shapes.didymos_like_primary(n_vertices=300), RHO)


def _polyhedral_secondary():
    # a lumpy ~80-m body without any symmetry (dense integrals): a Fibonacci sphere with random radii
    v, f = shapes.fibonacci_sphere_mesh(200)
    r = 80.0 * (1.0 + 0.15 * np.random.default_rng(7).uniform(-1.0, 1.0, size=len(v)))
    p = to_principal_frame(from_arrays(v * r[:, None], f))
    return bodies.polyhedron_body(p, RHO)


PAIRS = {
    "polyhedron-ellipsoid": lambda: (_primary(), bodies.ellipsoid_from_ratios(1.2, 1.1, 82.0, RHO)),
    "polyhedron-polyhedron": lambda: (_primary(), _polyhedral_secondary()),
    "polyhedron-sphere": lambda: (_primary(), bodies.sphere(82.0, RHO)),
    "ellipsoid-ellipsoid": lambda: (bodies.ellipsoid_from_ratios(1.1, 1.05, 390.0, RHO),
                                    bodies.ellipsoid_from_ratios(1.4, 1.3, 82.0, RHO)),
}


def _configs(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        R = rng.normal(size=3)
        R *= rng.uniform(900.0, 3000.0) / np.linalg.norm(R)
        yield R, Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()


@pytest.mark.parametrize("pair", sorted(PAIRS))
@pytest.mark.parametrize("order", [2, 3, 4, 5, 6])
def test_fused_equals_general(pair, order):
    A, B = PAIRS[pair]()
    mg = MutualGravity(order, G, A.integrals(order), B.integrals(order))
    ft = build_fused_tables(mg.TA, mg.TB, order)
    for R, C in _configs(8, seed=order):
        ref = mg.evaluate(R, C)
        V, dVdR, MB, MA = ft.evaluate(R, C, G)
        assert abs(V - ref.V) <= REL * abs(ref.V)
        assert np.linalg.norm(dVdR - ref.dVdR) <= REL * np.linalg.norm(ref.dVdR)
        if B.kind == "sphere":
            # a uniform sphere feels no torque (note §D.3): both paths give exactly zero
            assert np.all(MB == 0.0) and np.all(ref.torque_B == 0.0)
        else:
            assert np.linalg.norm(MB - ref.torque_B) <= REL * np.linalg.norm(ref.torque_B)
        scale = np.linalg.norm(R) * np.linalg.norm(ref.dVdR)
        assert np.linalg.norm(MA - ref.torque_A) <= REL * scale


def test_pruning_follows_the_zero_integrals():
    """An ellipsoid's odd moments vanish by symmetry: no odd-degree T_B' is computed, fewer pure-B
    terms than for a lumpy body; a sphere leaves only the pure-A polynomial."""
    A = _primary()
    N = 6
    TA = A.integrals(N)
    ell = build_fused_tables(TA, bodies.ellipsoid_from_ratios(1.2, 1.1, 82.0, RHO).integrals(N), N)
    lumpy = build_fused_tables(TA, _polyhedral_secondary().integrals(N), N)
    sph = build_fused_tables(TA, bodies.sphere(82.0, RHO).integrals(N), N)
    assert ell.rotated_degrees == (2, 4)
    assert lumpy.rotated_degrees == (2, 3, 4)
    assert ell.n_pure_b < lumpy.n_pure_b and ell.n_mixed < lumpy.n_mixed
    assert sph.n_pure_b == 0 and sph.n_mixed == 0 and sph.rotated_degrees == ()
    assert ell.n_pure_a == lumpy.n_pure_a == sph.n_pure_a


def test_hifi_model_kernels_agree():
    """The hifi model's right-hand side with the fused and the general kernel (same state)."""
    from fidelity.config import load_scenario
    from fidelity.setup import build_setup

    sc = load_scenario("didymos-stable").with_overrides({"primary.mesh": "default", "run.days": 1.0})
    y = None
    out = {}
    for k in ("fused", "general"):
        setup, m = build_setup(sc, "hifi", model_options={"gravity_kernel": k})
        if y is None:
            y = setup.y0.copy()
            y[13:17] = Rotation.from_euler("xyz", [0.3, -0.2, 2.9]).as_quat(scalar_first=True)
        f = np.empty(20)
        m.rhs(0.0, y, m.args, f)
        out[k] = f
    # dV/dt (force / reduced mass) and the angular accelerations, each relative to its own size
    for sl in (slice(3, 6), slice(10, 13), slice(17, 20)):
        ref = out["general"][sl]
        assert np.linalg.norm(out["fused"][sl] - ref) <= REL * np.linalg.norm(ref)
