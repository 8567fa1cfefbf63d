"""Fidelity checks: a catalogue of physics checks with versioned thresholds (``fidelity check``).

* :mod:`fidelity.checks.core` — registry, thresholds file, runner, table, JUnit XML;
* :mod:`fidelity.checks.catalogue` — loads the checks, one module per family, in table order:
  ``conservation``, ``limits`` (analytic limits), ``convergence``, ``crossmodel``, ``restart``,
  ``tides`` (tidal energy identity) and ``external`` (GUBAS replays, independent tidal checks); their
  systems and building blocks are in ``_systems``;
* :mod:`fidelity.checks.cli` — the ``fidelity check`` subcommand.

Python use::

    from fidelity.checks import load_thresholds, run_checks, select_checks, format_table
    res = run_checks(select_checks("ci"), load_thresholds())
    print(format_table(res)); all(r.passed for r in res)
"""

from fidelity.checks.core import (  # noqa: F401
    TIERS,
    Check,
    CheckContext,
    CheckError,
    CheckResult,
    CheckSkipped,
    Threshold,
    Thresholds,
    format_table,
    load_thresholds,
    register_check,
    registered_checks,
    run_checks,
    select_checks,
    write_junit,
)

__all__ = ["TIERS", "Check", "CheckContext", "CheckError", "CheckResult", "CheckSkipped", "Threshold",
           "Thresholds", "format_table", "load_thresholds", "register_check", "registered_checks",
           "run_checks", "select_checks", "write_junit"]
