"""``fidelity compare`` (entry point ``fidelity.commands: compare = comparisons.cli:register_compare``).

``fidelity compare <scenario|file.toml> [--years Y | --days D] [--order N] [--out DIR] [--set k=v ...]
[--no-rrd] [--no-mcap] [--initial-from hifi|simple] [--budget] [--ensemble M [--ensemble-seed S]
[--ensemble-perturbation RAD] [--scheduler ADDR | --workers N]] [--quiet]``

Runs the simple and the hifi model from one initial state (comparisons.compare), writes
``compare.rrd``, ``compare.mcap``, the PNG figures and ``report.md``/``report.json`` into DIR, and prints
the verdict and where the files are. ``--budget`` adds the error budget of every verdict check
(comparisons.budget), ``--ensemble M`` the ensemble comparison of a chaotic secondary
(comparisons.ensemble). Without ``--years``/``--days`` the length is
:data:`DEFAULT_YEARS` (about a minute on a laptop-class machine), not the scenario's 5 years; give
``--years 5`` for the paper's comparison. Exit codes as ``fidelity run``: 0 done (whatever the
verdict), 2 bad input, 3 an integration failure, 130 interrupted (files kept and readable).
"""

from __future__ import annotations

import datetime as _dt
import sys
from pathlib import Path

__all__ = ["register_compare", "DEFAULT_YEARS", "DEFAULT_SCENARIO"]

#: Default length of ``fidelity compare`` [yr] when neither --years nor --days is given.
DEFAULT_YEARS = 2.0
#: Default scenario of ``fidelity compare`` (the paper's stable case, Meyer+23 §5.1).
DEFAULT_SCENARIO = "didymos-stable"


def register_compare(subparsers) -> None:
    """Add the ``compare`` subcommand to the ``fidelity`` parser."""
    p = subparsers.add_parser(
        "compare", help="run the simple and hifi models from one state; figures, metrics, verdict, .rrd/.mcap",
        description="Cross-validate the sphere-ellipsoid (simple) and polyhedron-ellipsoid (hifi) models "
                    "(Meyer+23 §5) from one initial state.")
    p.add_argument("scenario", nargs="?", default=None,
                   help=f"built-in name or .toml file (default {DEFAULT_SCENARIO})")
    p.add_argument("--reference", metavar="REF.json",
                   help="compare both models with an external reference trajectory (README 'External reference "
                        "trajectories'): its inputs and t=0 state, hifi at its order, its sample times")
    from fidelity.cli import add_recording_options, add_scenario_options

    add_scenario_options(p, f"{DEFAULT_YEARS:g} yr")
    p.add_argument("--out", help="output directory (default runs/compare-<scenario>-<timestamp>)")
    p.add_argument("--no-rrd", action="store_true", help="do not write compare.rrd")
    p.add_argument("--no-mcap", action="store_true", help="do not write compare.mcap")
    p.add_argument("--initial-from", choices=("hifi", "simple", "each"), default="hifi",
                   help="model whose equilibrium (+ impact) is the common initial state (default hifi); "
                        "'each': every model from its own equilibrium + the same impact (the paper's set-up)")
    p.add_argument("--budget", action="store_true",
                   help="error budget of every verdict check: rerun each model at a 10x tighter tolerance and "
                        "hifi at order N+2; says whether each simple-hifi difference is resolved")
    p.add_argument("--ensemble", type=int, metavar="M",
                   help="run M >= 4 members per model with tiny attitude perturbations of the secondary and "
                        "compare distributions (tumbling secondaries); Lyapunov time in the report")
    p.add_argument("--ensemble-seed", type=int, default=None,
                   help="seed of the ensemble's perturbation axes and bootstrap (default 20230801)")
    p.add_argument("--ensemble-perturbation", type=float, default=None, metavar="RAD",
                   help="attitude perturbation of the members [rad] (default 1e-6)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="dask.distributed scheduler for the ensemble members (default: local process pool)")
    p.add_argument("--workers", type=int, help="processes of the local pool for the ensemble (default: CPUs)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_recording_options(p)
    p.set_defaults(func=_cmd_compare)


def _cmd_compare(args) -> int:
    from fidelity.cli import _scenario_from_args, recording_plan
    from fidelity.run import ProgressBar

    from .compare import run_compare

    reference = None
    if args.reference:
        from .reference_cli import scenario_from_reference

        scenario, reference = scenario_from_reference(args)
    else:
        if args.scenario is None:
            args.scenario = DEFAULT_SCENARIO
        if args.years is None and args.days is None:
            args.years = DEFAULT_YEARS
        scenario = _scenario_from_args(args)
    out = Path(args.out) if args.out else Path("runs") / (
        f"compare-{scenario.name}-{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}")
    factory = None
    if not args.quiet:
        def factory(label):
            print(f"fidelity compare: model {label}", file=sys.stderr)
            return ProgressBar()
    print(f"fidelity compare: {scenario.name}, {scenario.run.duration_s / 31557600.0:.4g} yr, hifi order "
          f"{scenario.hifi.order}, output in {out}", file=sys.stderr)
    from fidelity.config import ConfigError

    if args.ensemble is None and any(x is not None for x in (args.ensemble_seed, args.ensemble_perturbation,
                                                               args.scheduler, args.workers)):
        raise ConfigError("ensemble", "--ensemble-seed, --ensemble-perturbation, --scheduler and --workers "
                          "need --ensemble M")
    if args.scheduler is not None and args.workers is not None:
        raise ConfigError("workers", "--workers applies to the local process pool, not to --scheduler")
    eo = {k: v for k, v in (("seed", args.ensemble_seed), ("perturbation_rad", args.ensemble_perturbation),
                            ("scheduler", args.scheduler), ("workers", args.workers)) if v is not None}
    eo["progress"] = not args.quiet
    try:
        res = run_compare(scenario, out, mcap=not args.no_mcap, rrd=not args.no_rrd, initial_from=args.initial_from,
                          progress_factory=factory, reference=reference,
                          mcap_compression=None if args.mcap_compression == "none" else args.mcap_compression,
                          budget=args.budget, ensemble=args.ensemble, ensemble_options=eo,
                          record_plan=recording_plan(args, scenario))
    except KeyboardInterrupt:
        print(f"fidelity compare: interrupted; recordings closed and readable in {out} "
              f"(every sample so far)", file=sys.stderr)
        _print_files(out, None)
        return 130
    v = res.verdict
    if v is not None:
        from .budget import check_line

        mode = f", ensemble of {res.ensemble['members']} per model" if v.get("mode") == "ensemble" else ""
        print(f"verdict       : {v['overall'].upper()} (thresholds v{v['thresholds_version']}{mode})")
        for c in v["checks"]:
            print(check_line(c))
        for key in ("budget", "tumbling"):
            if (v.get(key) or {}).get("note"):
                print(f"  {key}: {v[key]['note']}")
        if res.ensemble is not None:
            print(f"  ensemble: {res.ensemble['horizon']}")
    if reference is not None and res.reference is not None:
        from .reference_cli import print_reference

        print_reference(res.reference)
    print(f"status        : {res.status}; wall time {res.wall_time_s:.1f} s (recording {res.record_time_s:.1f} s)")
    from fidelity.setup import describe_primary_shape

    for label, r in (res.results or {}).items():
        print(f"primary {label:<6s}: {describe_primary_shape(r.summary)}")
    _print_files(out, res)
    return res.exit_code


def _print_files(out: Path, res) -> None:
    out = Path(out)
    lines = [f"files in      : {out.resolve()}"]
    if (out / "report.md").exists():
        lines.append(f"  report      : {out / 'report.md'}  (+ report.json)")
    pngs = sorted(p.name for p in out.glob("*.png"))
    if pngs:
        lines.append(f"  figures     : {', '.join(pngs)}")
    if (out / "compare.rrd").exists():
        lines.append(f"  Rerun       : rerun {out / 'compare.rrd'}")
    if (out / "compare.mcap").exists():
        lines.append(f"  Foxglove    : open {out / 'compare.mcap'} in Foxglove, import the layout "
                     f"{out / 'compare.foxglove.json'}")
    print("\n".join(lines))
