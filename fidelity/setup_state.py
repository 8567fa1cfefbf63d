"""Set-up, part 2: the initial state of a run, the synchronous equilibrium and the impact.

Holds the synchronous rate with the secondary's and (optionally) the primary's figure terms
(Scheeres 2009, note §E.3: :func:`synchronous_rate`), the closed-form density and the separation
for a given period, the equilibrium state vector, the ``[initial_state]`` replacements, and the
DART-like kinetic impact (note §E.2: :func:`impact_delta_v`, :func:`delta_v_impact`,
:func:`apply_impact`) with the osculating elements used to report it. Frames: see
:mod:`fidelity.setup`. Re-exported by :mod:`fidelity.setup` (import from there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from fidelity.config import ConfigError, Scenario
from fidelity.setup_bodies import make_body
from fidelity.units import DEG, HOUR_S



def secondary_epsilon(body, r: float) -> float:
    """Secondary's figure term of the synchronous rate (Scheeres 2009; note §E.3).

    ``eps_B = 3/(2 r^2) (Ibar_z + Ibar_y - 2 Ibar_x)``, ``Ibar = I / M_B`` [m^2], principal moments
    along body x (long axis), y, z; for an ellipsoid ``= 3/(2r^2) (2a^2 - b^2 - c^2)/5``.
    ``r`` [m] separation. Dimensionless.
    """
    Ix, Iy, Iz = (float(v) for v in body.inertia)
    return 1.5 / r**2 * (Iz + Iy - 2.0 * Ix) / body.mass


def primary_epsilon(body, r: float) -> float:
    """First-order term of a fast-spinning, non-spherical primary (note §E.3, [derived], not from a source).

    ``eps_A = 3/(2 r^2) [Cbar_A - (Abar_A + Bbar_A)/2]`` after averaging the primary's degree-2 field
    over its spin (its J2 in the orbit plane). Zero for a sphere. ``r`` [m]; dimensionless.
    """
    A_, B_, C_ = (float(v) for v in body.inertia)
    return 1.5 / r**2 * (C_ - 0.5 * (A_ + B_)) / body.mass



def synchronous_rate(G: float, primary, secondary, r: float, include_primary_figure: bool = False) -> float:
    """Synchronous orbit/spin rate [rad/s] at separation ``r`` [m] (Scheeres 2009; note §E.3).

    ``thetadot^2 = mu/r^3 [1 + eps_B + eps_A]``, ``mu = G (M_A + M_B)``; ``eps_A`` only when
    ``include_primary_figure`` (models whose potential sees the primary's shape).
    """
    mu = G * (primary.mass + secondary.mass)
    eps = secondary_epsilon(secondary, r)
    if include_primary_figure:
        eps += primary_epsilon(primary, r)
    return math.sqrt(mu / r**3 * (1.0 + eps))


def closed_form_density(scenario: Scenario, period_s: float | None = None,
                        include_primary_figure: bool = False) -> float:
    """Bulk density [kg/m^3] whose synchronous period equals ``period_s`` (note §E.3).

    ``rho = (2 pi / P)^2 r^3 / (G Vol_tot (1 + eps))``, Vol_tot = volume of both bodies [m^3],
    ``eps`` from :func:`secondary_epsilon` (+ :func:`primary_epsilon`), which is independent of the
    density. Exact for the sphere–ellipsoid model, where the equilibrium is exact and the
    stroboscopic period is ``2 pi / thetadot``; a starting guess otherwise. Default ``period_s`` is
    ``run.orbit_period_h``.
    """
    P = scenario.run.orbit_period_h * HOUR_S if period_s is None else float(period_s)
    r = scenario.run.separation_m
    A = make_body(scenario.primary, "primary", 1.0)
    B = make_body(scenario.secondary, "secondary", 1.0)
    vol = A.mass + B.mass  # mass at unit density = volume [m^3]
    eps = secondary_epsilon(B, r) + (primary_epsilon(A, r) if include_primary_figure else 0.0)
    return (2.0 * math.pi / P) ** 2 * r**3 / (scenario.system.G * vol * (1.0 + eps))


def separation_for_period(G: float, primary, secondary, period_s: float,
                          include_primary_figure: bool = False, r_min: float | None = None) -> float:
    """Separation [m] whose synchronous period equals ``period_s`` [s] for the given bodies (note §E.3).

    Solves ``synchronous_rate(G, A, B, r) = 2 pi / P`` (Kepler's third law with the figure terms
    eps_B(r) + eps_A(r)) by Brent's method; the bodies' masses are fixed (the measured densities).
    Exact for the sphere–ellipsoid model (circular synchronous equilibrium); first order in the
    primary's figure for the hifi model, as its equilibrium (note §E.3). ``r_min`` [m]: the
    smallest admissible separation (default: the bodies' extents, contact).
    """
    n = 2.0 * math.pi / float(period_s)
    mu = G * (primary.mass + secondary.mass)
    r_kepler = (mu / n**2) ** (1.0 / 3.0)
    lo = max(float(r_min) if r_min is not None else 0.0, primary.max_extent + secondary.max_extent, 0.3 * r_kepler)
    hi = 3.0 * r_kepler

    def f(r: float) -> float:
        return synchronous_rate(G, primary, secondary, r, include_primary_figure) - n

    if not f(lo) > 0.0 > f(hi):
        raise ConfigError("run.orbit_period_h", f"no separation in [{lo:.6g}, {hi:.6g}] m gives the synchronous "
                          f"period {period_s / HOUR_S:.8g} h (the bodies would touch)")
    return float(brentq(f, lo, hi, xtol=1e-9, rtol=4 * np.finfo(float).eps))


def _quat_z(angle: float) -> np.ndarray:
    return np.array([math.cos(0.5 * angle), 0.0, 0.0, math.sin(0.5 * angle)])


def equilibrium_state(system, r: float, primary_period_s: float, include_primary_figure: bool = False) -> np.ndarray:
    """Synchronous-equilibrium state vector (20,) (note §E.3, in the DESIGN.md inertial layout).

    ``R = (r, 0, 0)``, ``V = (0, r thetadot, 0)`` (N frame; circular at the synchronous rate),
    ``QA = 1``, ``WA = (0, 0, 2 pi / P_A)`` (A frame), ``QB`` = 180 deg about z (long axis toward the
    primary), ``WB = (0, 0, thetadot)`` (B frame; B's z = N's z).
    """
    from mutual_potential.state import pack_state

    w = synchronous_rate(system.G, system.primary, system.secondary, r, include_primary_figure)
    return pack_state(R=(r, 0.0, 0.0), V=(0.0, r * w, 0.0), QA=(1.0, 0.0, 0.0, 0.0),
                      WA=(0.0, 0.0, 2.0 * math.pi / primary_period_s), QB=_quat_z(math.pi),
                      WB=(0.0, 0.0, w))


def _apply_initial_overrides(scenario: Scenario, y: np.ndarray, system=None) -> np.ndarray:
    """Replace parts of ``y`` by the explicit ``[initial_state]`` values.

    For a polyhedral body ``R_primary`` / ``R_secondary`` is the attitude of the **mesh's own (file)
    axes** (maps mesh-axis components to N). The model uses the mesh's principal frame
    (polyhedra.to_principal_frame, ``x_file = rotation @ x_principal + offset``), so the state's
    attitude is ``R(Q) = R_given @ poly.rotation``.
    """
    from mutual_potential.kernels.frames import dcm_to_quat
    from mutual_potential.state import QA, QB, R, V, WA, WB

    ini = scenario.initial_state
    y = y.copy()
    if ini.r_m is not None:
        y[R] = ini.r_m
    if ini.v_m_s is not None:
        y[V] = ini.v_m_s
    if ini.omega_primary_rad_s is not None:
        y[WA] = ini.omega_primary_rad_s
    if ini.omega_secondary_rad_s is not None:
        y[WB] = ini.omega_secondary_rad_s
    def attitude(R_given, body):
        R_given = np.asarray(R_given, dtype=float)
        poly = getattr(body, "polyhedron", None) if body is not None else None
        if poly is not None:
            R_given = R_given @ np.asarray(poly.rotation, dtype=float)
        return dcm_to_quat(np.ascontiguousarray(R_given))

    if ini.R_primary is not None:
        y[QA] = attitude(ini.R_primary, None if system is None else system.primary)
    if ini.R_secondary is not None:
        y[QB] = attitude(ini.R_secondary, None if system is None else system.secondary)
    return y


# --------------------------------------------------------------------------------------------
# Impact (note §E.2)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Impact:
    """A kinetic impact on the secondary.

    Attributes
    ----------
    dv_N : ndarray (3,)
        Velocity change of the secondary [m/s], N frame (added to the state's V, since R points A->B).
    dv_rth : ndarray (3,)
        The same in the orbit frame (e_r radial away from the primary, e_t along the orbital
        velocity, e_h orbit normal) [m/s].
    u_N : ndarray (3,)
        Impactor velocity relative to the secondary [m/s], N frame.
    n_N : ndarray (3,)
        Surface normal used by the formula (= e_t), N frame.
    beta, formula : the inputs.
    """

    dv_N: np.ndarray
    dv_rth: np.ndarray
    u_N: np.ndarray
    n_N: np.ndarray
    beta: float
    formula: str

    @property
    def magnitude(self) -> float:
        """|dv| [m/s]."""
        return float(np.linalg.norm(self.dv_N))


def _orbit_basis(R_N, V_N):
    """Orbit-frame unit vectors in N (note §E.2): ``e_r = R/|R|`` (away from the primary),
    ``e_h = unit(R x V)``, ``e_t = e_h x e_r``; R [m], V [m/s] relative, N frame."""
    R = np.asarray(R_N, dtype=float)
    V = np.asarray(V_N, dtype=float)
    er = R / np.linalg.norm(R)
    h = np.cross(R, V)
    eh = h / np.linalg.norm(h)
    return er, np.cross(eh, er), eh


def impact_delta_v(R_N, V_N, secondary_mass: float, beta: float, *, impactor_mass: float = 536.0,
                   impactor_speed: float = 6143.0, elevation: float = 10.0 * DEG, azimuth: float = 10.0 * DEG,
                   sign_radial: int = 1, sign_normal: int = 1, formula: str = "recommended") -> Impact:
    """Velocity change of the secondary by a kinetic impact (Meyer+23 §2, note §E.2).

    Orbit frame from the state: ``e_r = R/|R|`` (away from the primary), ``e_h = unit(R x V)``,
    ``e_t = e_h x e_r``. Impactor direction (note §E.2):
    ``u_hat = (s_r cos(el) sin(az), -cos(el) cos(az), s_h sin(el))`` in ``(e_r, e_t, e_h)``,
    ``u = |u| u_hat``, surface normal ``n_hat = e_t``.

    * ``formula="recommended"``: ``dv = (M_imp/M_B) [u + (beta - 1)(n_hat . u) n_hat]`` (ejecta recoil
      into the surface; the usual kinetic-impactor form, note §E.2 and §I item 4);
    * ``formula="as-printed"``: ``dv = (M_imp/M_B) [u + (beta - 1)(u_hat . u) n_hat]`` (paper's
      printed form; its ejecta term is prograde, see note §E.2).

    Parameters
    ----------
    R_N, V_N : array_like (3,)
        Secondary relative to primary [m] and inertial relative velocity [m/s], N frame.
    secondary_mass : float
        M_B [kg].
    beta : float
        Momentum-enhancement factor (dimensionless).
    impactor_mass : float
        M_imp [kg] (536 kg, DART).
    impactor_speed : float
        |u| [m/s] (6143 m/s).
    elevation, azimuth : float
        Out-of-plane and in-plane (radial) angles [rad] (10 deg each, paper).
    sign_radial, sign_normal : int
        s_r, s_h = +-1 (UNVERIFIED in the paper; note §E.2).
    formula : {"recommended", "as-printed"}

    Returns
    -------
    Impact
    """
    er, et, eh = _orbit_basis(R_N, V_N)
    ce, se = math.cos(elevation), math.sin(elevation)
    ca, sa = math.cos(azimuth), math.sin(azimuth)
    u_rth = impactor_speed * np.array([sign_radial * ce * sa, -ce * ca, sign_normal * se])
    n_rth = np.array([0.0, 1.0, 0.0])
    if formula == "recommended":
        proj = float(n_rth @ u_rth)
    elif formula == "as-printed":
        proj = float(np.linalg.norm(u_rth))  # u_hat . u = |u|
    else:
        raise ConfigError("impact.formula", f"unknown formula '{formula}'")
    dv_rth = impactor_mass / secondary_mass * (u_rth + (beta - 1.0) * proj * n_rth)
    basis = np.column_stack([er, et, eh])  # orbit-frame components -> N components
    return Impact(dv_N=basis @ dv_rth, dv_rth=dv_rth, u_N=basis @ u_rth, n_N=et, beta=float(beta),
                  formula=formula)


def delta_v_impact(R_N, V_N, dv_rth) -> Impact:
    """An impact given by its measured velocity change of the secondary (``impact.delta_v_rth_m_s``).

    ``dv_rth`` [m/s] in the orbit frame of the state (``e_r = R/|R|``, ``e_h = unit(R x V)``,
    ``e_t = e_h x e_r``, as :func:`impact_delta_v`); DART: along-track ``(0, -2.63e-3, 0)``
    (Naidu et al. 2024) or ``(0, -2.70e-3, 0)`` (Cheng et al. 2023). The impactor itself is not
    modelled: ``beta`` is None, ``u_N`` = 0, ``formula = "delta-v"``.
    """
    er, et, eh = _orbit_basis(R_N, V_N)
    dv = np.asarray(dv_rth, dtype=float)
    basis = np.column_stack([er, et, eh])
    return Impact(dv_N=basis @ dv, dv_rth=dv.copy(), u_N=np.zeros(3), n_N=et, beta=None, formula="delta-v")


def apply_impact(y: np.ndarray, impact: Impact) -> np.ndarray:
    """State after the impact: ``V += dv`` (R points A -> B, so the secondary's velocity change
    is the relative velocity change; the primary and both spins are unchanged, note §E.2)."""
    from mutual_potential.state import V

    y = y.copy()
    y[V] = y[V] + impact.dv_N
    return y


def osculating_elements(y: np.ndarray, mu: float) -> dict[str, float]:
    """Osculating a [m], e, i [rad] of the relative orbit of state ``y`` (note §E.8).

    Uses the shared diagnostics kernel of mutual_potential (one implementation of the elements).
    ``mu = G (M_A + M_B)`` [m^3 s^-2].
    """
    from mutual_potential.kernels import diagnostics as dg

    # The shared per-sample kernel computes the elements together with quantities that need the
    # potential and moments; only columns a, e, inc are used here (they depend on R, V, mu only).
    Y = np.ascontiguousarray(np.asarray(y, dtype=float).reshape(1, -1))
    out = np.empty((1, dg.N_DIAG))
    one = np.ones(3)
    dg.diagnostics_kernel(Y, np.zeros(1), float(mu), 0.0, 1.0, one, one, 1.0, out)  # G*(MA+MB) = mu
    cols = dg.DIAG_COLUMNS
    a, e, inc = out[0, cols.index("a_m")], out[0, cols.index("e")], out[0, cols.index("inc_rad")]
    return {"a_m": float(a), "e": float(e), "inc_rad": float(inc)}


