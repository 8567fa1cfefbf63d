"""A reference's states in our layout, its consistency with our diagnostics, a model's replay
and the difference metrics (report.json ``reference.models.<model>``)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np

from fidelity.reference.format import (ANGLE_TOL_RAD, KINEMATIC_RTOL, METRICS, REL_METRICS, Reference, _err,
                                       _matrices)

def state_from_reference(ref: Reference, rows=slice(None)) -> np.ndarray:
    """The reference's samples as our state vectors (n, 20) (DESIGN.md layout: N frame, principal
    body frames, scalar-first unit quaternions body -> N)."""
    from mutual_potential.kernels.frames import dcm_to_quat
    from mutual_potential.state import N_STATE, QA, QB, R, V, WA, WB

    c = {k: v[rows] for k, v in ref.columns.items()}
    CA, CB = _matrices(c, "C_AN"), _matrices(c, "C_BA")
    n = CA.shape[0]
    Y = np.empty((n, N_STATE))
    rotA, rotB = ref.rotations
    Y[:, WA] = np.column_stack([c["wA_A_x"], c["wA_A_y"], c["wA_A_z"]]) @ rotA  # = rotA^T w per row
    Y[:, WB] = np.column_stack([c["wB_B_x"], c["wB_B_y"], c["wB_B_z"]]) @ rotB
    rA = np.column_stack([c["rA_x_m"], c["rA_y_m"], c["rA_z_m"]])
    vA = np.column_stack([c["vA_x_m_s"], c["vA_y_m_s"], c["vA_z_m_s"]])
    for i in range(n):
        # GUBAS integrates in the primary's frame A (note §D.9) and does not re-orthonormalise its
        # matrices (errors ~1e-9): the dynamical state is rA, vA and the nearest rotations of C_AN,
        # C_BA; rN = C_AN rA carries C_AN's stretch (|rN|/|rA| - 1 ~ 5e-10, i.e. ~1 J in U).
        UA, _, VtA = np.linalg.svd(CA[i])
        CAo = UA @ VtA
        UB, _, VtB = np.linalg.svd(CB[i])
        CBo = UB @ VtB
        Y[i, R] = CAo @ rA[i]
        Y[i, V] = CAo @ vA[i]
        for M, sl in ((CAo @ rotA, QA), (CAo @ CBo @ rotB, QB)):
            q = dcm_to_quat(np.ascontiguousarray(M))
            Y[i, sl] = q / np.linalg.norm(q)
    return Y


def reference_table(ref: Reference) -> dict:
    """The reference as output-contract columns (fidelity.output; SI), for the recordings: the
    file's own Euler angles, energies and H, the separation and elements of its dynamical state
    (:func:`reference_state_quantities`) and the state itself (principal body frames)."""
    c = ref.columns
    Y = state_from_reference(ref)
    st = reference_state_quantities(ref, Y)
    deg = math.pi / 180.0
    tb = {"t_s": ref.t.copy(),
          "roll_rad": c["roll_deg"] * deg, "pitch_rad": c["pitch_deg"] * deg, "yaw_rad": c["yaw_deg"] * deg,
          "libration_rad": c["lib_3d_deg"] * deg, "separation_m": st["sep_m"], "a_m": st["a_m"], "e": st["e"], "energy_orbit_J": c["T_orb_J"] + c["U_J"], "energy_secondary_J": c["T_B_J"].copy(),
          "energy_primary_J": c["T_A_J"].copy(), "energy_free_J": c["T_orb_J"] + c["U_J"] + c["T_B_J"],
          "energy_total_J": c["E_J"].copy(), "energy_potential_J": c["U_J"].copy(),
          "Hx": c["HN_x"].copy(), "Hy": c["HN_y"].copy(), "Hz": c["HN_z"].copy()}
    names = ("rx_m", "ry_m", "rz_m", "vx_m_s", "vy_m_s", "vz_m_s", "qA_w", "qA_x", "qA_y", "qA_z", "wA_x", "wA_y",
             "wA_z", "qB_w", "qB_x", "qB_y", "qB_z", "wB_x", "wB_y", "wB_z")
    for i, nm in enumerate(names):
        tb[nm] = Y[:, i].copy()
    return tb


def consistency(ref: Reference, model) -> dict:
    """Our diagnostics of the reference's own states vs its derived columns, before any integration.

    Raises :class:`ReferenceError` when the Euler angles differ by more than ANGLE_TOL_RAD or a, e by
    more than KINEMATIC_RTOL (the file does not follow the documented conventions — synchronous frame
    x_S = -r_hat, 1-2-3 angles, osculating elements with mu = G (M_A + M_B)). Returns the physics
    comparison at identical states: max |U_ours - U_ref| / |U_ref(0)| (the mutual potential of the
    reference's order), the same for the rotational energies, and the angle residuals [rad].
    """
    c = ref.columns
    Y = state_from_reference(ref)
    d = model.diagnostics(ref.t, Y)
    deg = math.pi / 180.0
    out = {}
    for col, mine in (("roll_deg", "roll_rad"), ("pitch_deg", "pitch_rad"), ("yaw_deg", "yaw_rad")):
        diff = np.abs(np.mod(d[mine] - c[col] * deg + math.pi, 2 * math.pi) - math.pi)
        out[f"{mine}_max_abs"] = float(np.max(diff))
        if np.max(diff) > ANGLE_TOL_RAD:
            j = int(np.argmax(diff))
            raise _err(f"data_file.{col}", f"{col} differs from the 1-2-3 angle of B w.r.t. the synchronous frame "
                       f"(x_S = -r_hat, z_S along r x v) of the file's own state by {diff[j]:.3g} rad at row {j + 1} "
                       f"(t = {ref.t[j]:g} s)", ref.path.name)
    # the file's a_m, e are documented as elements of (rN, vN) with mu = G (M_A + M_B)
    mu = ref.scenario.system.G * (ref.masses[0] + ref.masses[1])
    rN = np.column_stack([c["rN_x_m"], c["rN_y_m"], c["rN_z_m"]])
    vN = np.column_stack([c["vN_x_m_s"], c["vN_y_m_s"], c["vN_z_m_s"]])
    aN, eN = _elements(rN, vN, mu)
    st = reference_state_quantities(ref, Y)
    for col, mine in (("a_m", aN), ("e", eN)):
        diff = np.abs(mine - c[col])
        sc = np.abs(c["a_m"]) if col == "a_m" else 1.0
        if np.max(diff / sc) > KINEMATIC_RTOL:
            raise _err(f"data_file.{col}", f"{col} is not the osculating element of the file's (rN, vN) with mu = "
                       f"G (M_A + M_B) (max difference {np.max(diff):.3g})", ref.path.name)
        # what the file's column differs from the same element of the dynamical state (rA, vA)
        out[f"{col}_column_vs_state_max_abs"] = float(np.max(np.abs(c[col] - st[col])))
    out["sep_m_column_vs_state_max_abs"] = float(np.max(np.abs(c["sep_m"] - st["sep_m"])))
    U0 = abs(c["U_J"][0])
    out["potential_max_rel_diff"] = float(np.max(np.abs(d["energy_potential_J"] - c["U_J"])) / U0)
    out["T_A_max_rel_diff"] = float(np.max(np.abs(d["energy_primary_J"] - c["T_A_J"])) / abs(c["T_A_J"][0]))
    out["T_B_max_rel_diff"] = float(np.max(np.abs(d["energy_secondary_J"] - c["T_B_J"])) / abs(c["T_B_J"][0]))
    out["E_total_max_rel_diff"] = float(np.max(np.abs(d["energy_total_J"] - c["E_J"])) / abs(c["E_J"][0]))
    return out


def _elements(r: np.ndarray, v: np.ndarray, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """Osculating a [m] and e of relative states r [m], v [m/s] (rows), mu [m^3 s^-2] (note §E.8):
    a = 1/(2/r - v^2/mu), e = |((v^2 - mu/r) r - (r.v) v)| / mu."""
    rn = np.linalg.norm(r, axis=1)
    v2 = np.sum(v * v, axis=1)
    a = 1.0 / (2.0 / rn - v2 / mu)
    ev = ((v2 - mu / rn)[:, None] * r - np.sum(r * v, axis=1)[:, None] * v) / mu
    return a, np.linalg.norm(ev, axis=1)


def reference_state_quantities(ref: Reference, Y: np.ndarray | None = None) -> dict:
    """Separation, osculating a, e and the N-frame position of the reference's dynamical state
    (state_from_reference: rA, vA with the orthonormalised C_AN) — what the reference code integrated.
    GUBAS's rN = C_AN rA columns carry C_AN's non-orthonormality (8.7e-9 at the end of the order-4
    run), which moves its sep_m/a_m/e columns by up to ~2e-5 m in a; |rA|, |vA|, rA.vA do not."""
    from mutual_potential.state import R, V

    Y = state_from_reference(ref) if Y is None else Y
    mu = ref.scenario.system.G * (ref.masses[0] + ref.masses[1])
    a, e = _elements(Y[:, R], Y[:, V], mu)
    return {"sep_m": np.linalg.norm(Y[:, R], axis=1), "a_m": a, "e": e, "R_N": Y[:, R].copy()}


def reference_differences(ref: Reference, table: Mapping[str, np.ndarray]) -> dict:
    """A model's output vs the reference at the reference's sample times (aligned by index; the
    model's grid t_k = k * cadence is the reference's, asserted).

    Returns ``{"n_samples", "t_end_s", "max_abs_diff": {roll_rad, pitch_rad, yaw_rad (wrapped to
    [-pi, pi)), separation_m, a_m, e, position_m (|R_model - R_ref|)}, "t_of_max_s": {...},
    "max_rel_diff": {"energy_total": max |E - E_ref| / |E_ref(0)|}}`` (SI).
    """
    t = np.asarray(table["t_s"], float)
    n = min(t.size, ref.t.size)
    if n == 0:
        return {"n_samples": 0, "t_end_s": None, "max_abs_diff": dict.fromkeys(METRICS),
                "t_of_max_s": dict.fromkeys(METRICS), "max_rel_diff": dict.fromkeys(REL_METRICS)}
    if np.max(np.abs(t[:n] - ref.t[:n])) > 1e-9 * max(1.0, ref.info["output_cadence_s"]):
        raise AssertionError("model samples are not at the reference's sample times")
    c = ref.columns
    deg = math.pi / 180.0
    st = reference_state_quantities(ref)
    refv = {"roll_rad": c["roll_deg"] * deg, "pitch_rad": c["pitch_deg"] * deg, "yaw_rad": c["yaw_deg"] * deg,
            "separation_m": st["sep_m"], "a_m": st["a_m"], "e": st["e"]}
    mx, at = {}, {}
    for k, r in refv.items():
        dlt = np.asarray(table[k][:n], float) - r[:n]
        if k.endswith("_rad"):
            dlt = np.mod(dlt + math.pi, 2 * math.pi) - math.pi
        j = int(np.argmax(np.abs(dlt)))
        mx[k], at[k] = float(abs(dlt[j])), float(t[j])
    R = np.column_stack([table["rx_m"][:n], table["ry_m"][:n], table["rz_m"][:n]])
    Rr = st["R_N"][:n]
    dp = np.linalg.norm(R - Rr, axis=1)
    j = int(np.argmax(dp))
    mx["position_m"], at["position_m"] = float(dp[j]), float(t[j])
    dE = np.abs(np.asarray(table["energy_total_J"][:n], float) - c["E_J"][:n]) / abs(c["E_J"][0])
    return {"n_samples": int(n), "t_end_s": float(t[n - 1]), "max_abs_diff": mx, "t_of_max_s": at,
            "max_rel_diff": {"energy_total": float(np.max(dE))}}


def check_prefix(ref: Reference) -> str:
    """Name prefix of this reference's checks in fidelity/thresholds.toml: ``reference.<code>.<name>``."""
    return f"reference.{ref.code}.{ref.name}"


def run_reference(ref: Reference, model: str, *, days: float | None = None, out_dir=None, **kw):
    """Integrate ``model`` from the reference's t0 state (hifi at the reference's order) on its
    sample grid (optionally only the first ``days``); returns the fidelity.run RunResult."""
    from fidelity.run import run_scenario
    from fidelity.setup import build_setup

    sc = ref.scenario if days is None else ref.scenario.with_overrides({"run.days": float(days)})
    setup, _ = build_setup(sc, "hifi")
    return run_scenario(sc, model, out_dir=out_dir, y0=setup.y0, y_pre_impact=setup.y0, **kw)


def shared_gubas_path(name: str) -> Path | None:
    """``../shared/data/gubas/<name>.json`` relative to the working directory or the project root,
    or None when absent."""
    rel = Path("..") / "shared" / "data" / "gubas" / f"{name}.json"
    for base in (Path.cwd(), Path(__file__).resolve().parents[2]):
        p = base / rel
        if p.is_file():
            return p
    return None
