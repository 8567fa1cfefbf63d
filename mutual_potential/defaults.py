"""Defaults shared by the integrator API (mutual_potential.integrate) and the scenario layer
(fidelity.config ``[integrator]``), kept here so both read one value without importing numba."""

#: Largest number of integrator steps per chunk call before the run stops with status "max_steps"
#: (1e8: the value every scenario run has used through ``[integrator] max_steps``; the direct API
#: default was 5e7 before issue 12 made the two one number).
DEFAULT_MAX_STEPS = 100_000_000
