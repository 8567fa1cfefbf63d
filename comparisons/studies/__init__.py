"""The paper's experiments as one-command studies: ``fidelity study <name>``.

Each study reproduces one group of results of Meyer et al. (2023) with the project's own models and
writes PNG figures, a data file (JSON or Parquet) and a short Markdown summary into ``OUT/<name>/``:

==================  ================================================================================
name                what (paper section / figures)
==================  ================================================================================
long-term           200-year runs of the stable (1.2/1.1) and unstable (1.4/1.3) shapes: energies,
                    a, e, libration with Goldreich–Sari and Jacobson–Scheeres overlays (§4, Figs.
                    energy_*, elements_*, analytic_*)
dissipation-rates   tidal vs NPA dissipation power against separation and spin-axis offset (§3.3,
                    Figs. dissipation_compare, dissipation_compare_oblq)
integrator-check    200-year total energy, dissipative vs conservative (§3.4, Fig. integrator_check)
other-shapes        libration damping of six more secondary shapes (Appendix, Fig. other_shapes)
qk                  Q_A/k_A and Q_B/k_B in {1e4, 1e5, 1e6} (§8, Figs. QKprim_*, QKsec_*)
shape-grid          5-year maps over an a/b x b/c grid (§6, Figs. EB_delta, EF_delta, Lib_max, Lib_delta,
                    ecc_max, ecc_delta, and the beta = 3 Euler-angle map of Fig. 1)
byorp               B versus Q_A/k_A in BYORP–tide equilibrium with its uncertainty envelope (§7)
==================  ================================================================================

Sweeps (shape-grid, and the sets of runs of the other run-based studies) go through
:func:`comparisons.sweep.run_sweep`: a local process pool by default (``--workers N``), an existing
Dask cluster with ``--scheduler tcp://host:8786``; every point is stored as it finishes, a rerun
resumes, failures are recorded.

Command line (contributed to ``fidelity`` through the entry point group ``fidelity.commands``, entry
point ``study = "comparisons.studies:register"``; also ``python -m comparisons.studies``)::

    fidelity study <name> [--out DIR] [--years Y] [--model simple|hifi] [--order N] [--workers N]
                          [--scheduler tcp://host:8786] [--grid N] [--set section.key=value ...]
                          [--cadence S] [--retry-failed] [--quiet]

Python: ``run_study(name, StudyOptions(...)) -> dict`` (the study's summary data).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from fidelity.config import ConfigError, parse_override
from mutual_potential.models import available_models

from ._common import StudyOptions

__all__ = ["STUDIES", "StudyOptions", "run_study", "register", "main"]

#: study name -> (module, one-line description)
STUDIES = {
    "long-term": ("long_term", "200-yr stable/unstable runs with analytic overlays (Meyer+23 §4)"),
    "dissipation-rates": ("dissipation_rates", "tidal vs NPA dissipation power (Meyer+23 §3.3)"),
    "integrator-check": ("integrator_check", "200-yr energy, dissipative vs conservative (Meyer+23 §3.4)"),
    "other-shapes": ("other_shapes", "libration damping of six more shapes (Meyer+23 Appendix)"),
    "qk": ("qk", "Q/k of primary and secondary in 1e4..1e6 (Meyer+23 §8)"),
    "shape-grid": ("shape_grid", "5-yr maps over a/b x b/c (Meyer+23 §6, Fig. 1)"),
    "byorp": ("byorp", "B vs Q_A/k_A in BYORP-tide equilibrium (Meyer+23 §7)"),
    "hera-forecast": ("hera_forecast", "post-DART Monte Carlo to Hera's arrival and survey (Meyer+23 §1, §6)"),
    "hera-constraint": ("hera_constraint", "posterior over Q_B/k_B from Hera observations; detectability"),
    "hera-crosscheck": ("hera_crosscheck", "forecast members rerun in simple and hifi (fidelity compare)"),
}


def _module(name: str):
    if name not in STUDIES:
        raise ConfigError("study", f"unknown study '{name}' (available: {', '.join(STUDIES)})")
    return importlib.import_module(f"comparisons.studies.{STUDIES[name][0]}")


def run_study(name: str, opts: StudyOptions | None = None) -> dict:
    """Run the study ``name`` with options ``opts``; returns its summary data (also written to disk)."""
    mod = _module(name)
    opts = StudyOptions() if opts is None else opts
    if opts.model not in available_models():
        raise ConfigError("model", f"unknown model '{opts.model}' ({' or '.join(available_models())})")
    if opts.years is not None and not opts.years > 0:
        raise ConfigError("years", f"must be > 0, got {opts.years}")
    if opts.workers is not None and opts.workers < 1:
        raise ConfigError("workers", f"must be >= 1, got {opts.workers}")
    if opts.cadence_s is not None and not opts.cadence_s > 0:
        raise ConfigError("cadence", f"must be > 0, got {opts.cadence_s}")
    return mod.run(opts)


def register(subparsers) -> None:
    """Add ``study`` to the ``fidelity`` command line (entry point group ``fidelity.commands``)."""
    lines = "\n".join(f"  {k:<18} {v[1]}" for k, v in STUDIES.items())
    p = subparsers.add_parser(
        "study", help="reproduce one of the paper's studies (figures, data, summary)",
        description="Run one of the paper's studies and write PNGs, a data file and summary.md into "
                    "OUT/<name>/.\n\nstudies:\n" + lines,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("name", choices=list(STUDIES), metavar="name", help="study to run (see above)")
    p.add_argument("--out", default="studies", help="parent output directory (default: ./studies)")
    p.add_argument("--years", type=float, help="run length in Julian years (default: the study's, 200 or 5)")
    p.add_argument("--model", default="simple", choices=available_models(),
                   help="simple (sphere-ellipsoid) or hifi (polyhedral primary, order --order)")
    p.add_argument("--order", type=int, default=4, help="expansion order of the hifi model (default 4)")
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786 (instead of local workers)")
    p.add_argument("--grid", type=int, help="shape-grid points per axis (default 21)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="scenario override applied to every run (TOML literal; repeatable)")
    p.add_argument("--cadence", type=float, help="output cadence in seconds (default: the scenario's 600 s)")
    p.add_argument("--retry-failed", action="store_true", help="recompute points stored as failed")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    g = p.add_argument_group("hera-forecast / hera-constraint")
    g.add_argument("--members", type=int, help="hera-forecast: Monte Carlo members (default 256)")
    g.add_argument("--seed", type=int, help="hera-forecast: random seed of the ensemble (default 2022)")
    g.add_argument("--arrival", help="hera-forecast: arrival epoch, ISO 8601 UTC (default Hera's planned 2026-11-15)")
    g.add_argument("--survey-days", type=float, help="hera-forecast: survey window after arrival [days] (default 182.6)")
    g.add_argument("--primary", choices=("oblate", "radar"),
                   help="hera-forecast: Didymos shape of the members (default oblate, see README 'After DART')")
    g.add_argument("--observations", help="hera-constraint: observations file (.toml or .csv)")
    g.add_argument("--forecast", help="hera-constraint, hera-crosscheck: directory of a hera-forecast study "
                                      "(default OUT/hera-forecast)")
    p.set_defaults(func=_cmd_study)


def options_from_args(args) -> StudyOptions:
    overrides = dict(parse_override(item) for item in args.overrides)
    extra = {k: getattr(args, k, None) for k in ("members", "seed", "arrival", "survey_days", "primary",
                                                 "observations", "forecast")}
    return StudyOptions(out=Path(args.out), years=args.years, model=args.model, order=args.order,
                        workers=args.workers, scheduler=args.scheduler, grid=args.grid, overrides=overrides,
                        cadence_s=args.cadence, progress=not args.quiet, retry_failed=args.retry_failed,
                        extra={k: v for k, v in extra.items() if v is not None})


def _cmd_study(args) -> int:
    from fidelity import signals

    opts = options_from_args(args)
    result = run_study(args.name, opts)
    out = Path(opts.out) / args.name
    if signals.received() is not None:  # the sweep kept its finished points and returned: still an interrupt
        raise signals.Interrupted(signals.received())
    print(f"study {args.name}: files in {out}")
    for f in result.get("files", []):
        print(f"  {f}")
    return 0 if result.get("ok", True) else 3


def main(argv=None) -> int:
    """``python -m comparisons.studies <name> ...`` (same options as ``fidelity study``)."""
    parser = argparse.ArgumentParser(prog="python -m comparisons.studies")
    sub = parser.add_subparsers(dest="command")
    register(sub)
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] != "study":
        argv = ["study"] + argv
    args = parser.parse_args(argv)
    from fidelity import signals

    try:
        with signals.handled():
            return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"fidelity study: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fidelity study: interrupted; finished points are kept (rerun to resume)", file=sys.stderr)
        return 130
