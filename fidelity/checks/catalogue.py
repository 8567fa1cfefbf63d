"""The fidelity-check catalogue (``fidelity check``): what is measured, on which explicit system.

Every check calls the library — models (``mutual_potential.models.build_model``), integrators
(``mutual_potential.integrate``), the expansion (``mutual_potential.expansion``), exact gravity
(``polyhedra.gravity``), the set-up and run layer (``fidelity.setup``, ``fidelity.run``) — and
compares; none re-implements physics. Bounds, units and reasons: ``fidelity/thresholds.toml``.

Systems (explicit, independent of the built-in scenarios):

* primary: the sphere R_A = 390 m (Meyer+23 Table 1) for the simple model; for hifi the generated
  Didymos-like polyhedron ``polyhedra.shapes.didymos_like_primary()`` (ci tier; no data needed) or
  the radar shape ``../shared/data/didymos/didymos_primary.obj`` (full tier; skipped when absent);
* secondary: the ellipsoid a/b = 1.2, b/c = 1.1, R_B = 82 m (Meyer+23 Table 2);
* rho = 2200 kg m^-3, G = 6.674e-11, r = 1200 m, P_A = 2.26 h; initial state = the synchronous
  equilibrium of ``fidelity.setup.equilibrium_state`` (with the primary-figure term for hifi,
  note §E.3) plus the beta = 3 DART-like kick of ``fidelity.setup.impact_delta_v`` (note §E.2).

Normalisations used throughout (so that the numbers are comparable between models):

* energy error: ``max_t |E(t) - E(0)| / |E_free(0)|`` with E the total mechanical energy and
  E_free = orbit + secondary rotation (note §E.9) — the primary's spin energy (~100x larger, nearly
  constant) is left out of the denominator so that it cannot hide an error;
* angular-momentum error: ``max_t |H(t) - H(0)| / (m |R(0) x V(0)|)`` — relative to the orbital
  angular momentum (the part that exchanges with the spins), not to |H| which the primary's spin
  dominates (x25);
* scaled state difference: the integrator's own atol scale (``integrate.atol_scale``: |R0| for R,
  |V0| for V, 1 for quaternions, |w0| for the rates), max over components and samples.
"""

from __future__ import annotations

# Registration order is the order of the table and of the run (checks sharing a run stay adjacent).
from fidelity.checks import conservation
from fidelity.checks import limits
from fidelity.checks import convergence
from fidelity.checks import crossmodel
from fidelity.checks import restart
from fidelity.checks import tides
from fidelity.checks import external  # GUBAS replays and the independent tidal checks
