"""``fidelity compare --reference REF.json``: the scenario of a reference and the printed summary
(kept apart from comparisons/cli.py so that the compare command stays small)."""

from __future__ import annotations

from fidelity.config import ConfigError, parse_override
from fidelity.units import DAY_S, YEAR_S

__all__ = ["scenario_from_reference", "print_reference"]


def scenario_from_reference(args):
    """``(scenario, reference)`` for ``fidelity compare --reference``: the reference's scenario
    (fidelity.reference.load_reference, validated before any work), ``--set`` overrides, and
    ``--days/--years`` as a prefix of the reference (at most its length). A positional scenario,
    ``--order`` or ``--initial-from`` other than hifi are errors: the reference fixes them."""
    from fidelity.reference import load_reference

    if args.scenario is not None:
        raise ConfigError("scenario", "give either a scenario or --reference, not both (the reference's inputs "
                          "define the scenario)")
    if args.order is not None:
        raise ConfigError("order", "--order cannot be combined with --reference: hifi runs at the reference's "
                          "expansion_order")
    if args.initial_from != "hifi":
        raise ConfigError("initial_from", "--initial-from cannot be combined with --reference: both models start "
                          "from the reference's t = 0 state")
    ref = load_reference(args.reference)
    over = dict(parse_override(item) for item in args.overrides)
    for k in over:
        if k.split(".")[0] in ("initial_state", "hifi", "primary", "secondary", "system"):
            raise ConfigError(k, "the reference fixes the bodies, G, the order and the initial state; only "
                              "integrator/run/dissipation/options fields can be overridden")
    length = None
    if args.years is not None:
        length = args.years * YEAR_S
    elif args.days is not None:
        length = args.days * DAY_S
    if length is not None:
        if length > ref.duration_s * (1.0 + 1e-12):
            raise ConfigError("days", f"the reference covers {ref.duration_s / DAY_S:.6g} d; --days/--years must "
                              "not exceed it")
        over["run.days"] = length / DAY_S
        over.pop("run.years", None)
    sc = ref.scenario.with_overrides(over) if over else ref.scenario
    return sc, ref


def print_reference(sec: dict) -> None:
    """Print the reference block of the report (one line per model and metric)."""
    from fidelity.reference import METRICS, REL_METRICS

    print(f"reference     : {sec['code']} {sec['name']} (order {sec['order']}, {sec['n_samples']} samples); the verdict "
          f"above is decided by its limits ({sec['threshold_prefix']}.* in fidelity/thresholds.toml, none: not "
          "assessed); the [compare] checks are for the paper's impact set-up")
    for lab, d in sec["models"].items():
        parts = []
        for m in METRICS + REL_METRICS:
            v = d["max_abs_diff"].get(m) if m in METRICS else d["max_rel_diff"].get(m)
            tag = {True: "", False: " FAIL", None: ""}[d["passed"][m]]
            lim = f" (<= {d['limits'][m]:.2g}{tag})" if d["limits"][m] is not None else ""
            parts.append(f"{m} {v:.3g}{lim}")
        print(f"  {lab:<6s} max |model - reference|: " + "; ".join(parts))
