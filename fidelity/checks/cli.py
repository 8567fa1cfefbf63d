"""``fidelity check`` subcommand (registered in-tree by fidelity.cli through :func:`register`).

::

    fidelity check [--tier ci|full] [--junit FILE] [--only NAME ...] [--thresholds FILE] [--list] [--quiet]

Runs the fidelity-check catalogue (fidelity/checks/catalogue.py) against the thresholds of
``fidelity/thresholds.toml``, prints a table (name, value, threshold, unit, PASS/FAIL, time),
optionally writes a JUnit XML report, and exits 0 when every check passed (skips allowed),
1 when any check failed or crashed, 2 on bad input (unknown tier/check, malformed thresholds).
"""

from __future__ import annotations

import sys

__all__ = ["register", "cmd_check", "EXIT_ALL_PASSED", "EXIT_CHECK_FAILED"]

EXIT_ALL_PASSED = 0
EXIT_CHECK_FAILED = 1


def register(subparsers) -> None:
    """Add the ``check`` parser to ``fidelity``'s subparsers (entry-point protocol of fidelity.cli)."""
    p = subparsers.add_parser(
        "check", help="run the fidelity-check catalogue (conservation, analytic limits, convergence, "
        "cross-model agreement, exact restart)",
        description="Run the fidelity checks of the chosen tier; each has a threshold and its reason in "
        "fidelity/thresholds.toml. Exit code 0: all passed; 1: a check failed; 2: bad input.")
    p.add_argument("--tier", choices=("ci", "full"), default="ci",
                   help="ci: the few-minute CI set (default); full: also long spans, tight tolerances, radar shape")
    p.add_argument("--junit", metavar="FILE", help="also write a JUnit XML report to FILE")
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these checks (names or shell patterns)")
    p.add_argument("--thresholds", metavar="FILE", help="use this thresholds file instead of the packaged one")
    p.add_argument("--list", action="store_true", help="list the checks of the tier with their thresholds and exit")
    p.add_argument("--quiet", action="store_true", help="no per-check progress lines on stderr")
    p.set_defaults(func=cmd_check)


def cmd_check(args) -> int:
    from fidelity.checks.core import (CheckError, format_table, load_thresholds, print_progress, run_checks,
                                      select_checks, write_junit)
    from fidelity.config import ConfigError

    try:
        thr = load_thresholds(args.thresholds)
        checks = select_checks(args.tier, args.only)
        missing = [c.name for c in checks if c.name not in thr.entries]
        if missing:
            raise CheckError(f"{thr.source} has no threshold for: {', '.join(missing)}")
    except CheckError as exc:
        raise ConfigError("check", str(exc)) from None
    if args.junit:  # [integrity] an unwritable report path is bad input, found before the checks run
        from fidelity.preflight import check_file_target

        check_file_target(args.junit, "junit", "report.xml")
    if args.list:
        for c in checks:
            t = thr.entries[c.name]
            print(f"{c.name:<48} {c.tier:<4}  <= {t.value:.3g} {t.unit}\n    {c.description}\n    bound: {t.reason}")
        return EXIT_ALL_PASSED
    if not args.quiet:
        print(f"fidelity check: tier {args.tier}, {len(checks)} checks, thresholds version {thr.version}",
              file=sys.stderr)
    results = run_checks(checks, thr, tier=args.tier, progress=None if args.quiet else print_progress())
    print(format_table(results, thr))
    if args.junit:
        path = write_junit(results, args.junit, tier=args.tier, thresholds=thr)
        print(f"JUnit report: {path}")
    return EXIT_ALL_PASSED if all(r.passed for r in results) else EXIT_CHECK_FAILED
