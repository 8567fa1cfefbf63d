"""Check runner of ``fidelity check``: registry, thresholds file, results table and JUnit XML.

A *check* is a named measurement of one physical property of the library (a conservation law, an
analytic limit, a convergence rate, a cross-model agreement, a bit-identity) that returns one
number; its acceptance bound, the unit of both and the *reason* for the bound live in the one
versioned file ``fidelity/thresholds.toml`` (package data) — never in the code. A check passes
when its value is finite and ``value <= threshold`` (every check is phrased as "this error /
ratio / count is at most ...").

Tiers: ``ci`` checks run in a few minutes (part of ``.ci/run``); ``full`` checks take longer
(long spans, tighter tolerances, the radar shape). ``--tier full`` runs both.

Checks are registered with :func:`register_check`; a check function takes a :class:`CheckContext`
(memoised shared runs, so that e.g. the energy and angular-momentum checks of one trajectory
integrate it once) and returns the value (a float) or ``(value, message)``. It raises
:class:`CheckSkipped` when an optional input (the radar shape) is absent.
"""

from __future__ import annotations

import fnmatch
import math
import os
import platform
import socket
import sys
import tempfile
import time
import traceback
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from fidelity.io_util import atomic_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10 (the tomli backport, pyproject.toml)
    import tomli as tomllib

__all__ = [
    "TIERS",
    "CheckError",
    "CheckSkipped",
    "Threshold",
    "Thresholds",
    "CheckResult",
    "Check",
    "CheckContext",
    "register_check",
    "registered_checks",
    "select_checks",
    "load_thresholds",
    "run_checks",
    "format_table",
    "write_junit",
]

#: Tiers in increasing cost; running a tier runs every check of that tier and of the cheaper ones.
TIERS = ("ci", "full")


class CheckError(ValueError):
    """Bad input to the check runner (unknown tier or check name, malformed thresholds file)."""


class CheckSkipped(Exception):
    """Raised by a check whose optional input is absent (e.g. the radar shape file)."""


# --------------------------------------------------------------------------------------------
# Thresholds file
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Threshold:
    """One entry of thresholds.toml: the acceptance bound ``value`` [``unit``] and its ``reason``."""

    name: str
    value: float
    unit: str
    reason: str


@dataclass(frozen=True)
class Thresholds:
    """The parsed thresholds file: ``version`` and ``entries`` (check name -> :class:`Threshold`)."""

    version: str
    entries: Mapping[str, Threshold]
    source: str

    def __getitem__(self, name: str) -> Threshold:
        try:
            return self.entries[name]
        except KeyError:
            raise CheckError(f"thresholds file {self.source} has no entry for check '{name}'") from None


def read_thresholds_file(path: str | os.PathLike | None = None) -> tuple[dict, str]:
    """The parsed TOML of a thresholds file and its name for messages: ``path``, or the packaged
    ``fidelity/thresholds.toml`` (both tables: ``[checks]`` of this module and ``[compare]`` of
    comparisons.metrics). Raises CheckError for a missing file or invalid TOML."""
    if path is None:
        entry = resources.files("fidelity") / "thresholds.toml"
        source = "fidelity/thresholds.toml"
        try:
            with entry.open("rb") as fh:
                return tomllib.load(fh), source
        except FileNotFoundError:
            raise CheckError("the packaged fidelity/thresholds.toml is missing") from None
        except tomllib.TOMLDecodeError as exc:
            raise CheckError(f"{source}: invalid TOML: {exc}") from None
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh), str(path)
    except FileNotFoundError:
        raise CheckError(f"thresholds file not found: '{path}'") from None
    except tomllib.TOMLDecodeError as exc:
        raise CheckError(f"{path}: invalid TOML: {exc}") from None


def load_thresholds(path: str | os.PathLike | None = None) -> Thresholds:
    """Read and validate the thresholds file (default: the packaged ``fidelity/thresholds.toml``).

    Layout::

        version = "..."
        [checks."<check name>"]
        value = <float>      # acceptance bound: the check passes if its value <= this
        unit = "<unit>"      # unit of value and threshold ("1" = dimensionless)
        reason = "<why this bound>"

    Raises
    ------
    CheckError
        Missing file, invalid TOML, a missing ``version``, or an entry without a finite ``value``,
        a ``unit`` or a non-empty ``reason`` (the message names the entry and the field).
    """
    doc, source = read_thresholds_file(path)
    if "version" not in doc or not str(doc["version"]).strip():
        raise CheckError(f"{source}: top-level key 'version' is missing")
    extra = set(doc) - {"version", "checks", "compare"}  # [compare]: comparisons/metrics.py
    if extra:
        raise CheckError(f"{source}: unknown top-level key(s) {sorted(extra)}")
    checks = doc.get("checks", {})
    if not isinstance(checks, Mapping):
        raise CheckError(f"{source}: [checks] must be a table")
    entries = {}
    for name, e in checks.items():
        where = f"{source}: checks.\"{name}\""
        if not isinstance(e, Mapping):
            raise CheckError(f"{where} must be a table with value, unit, reason")
        unknown = set(e) - {"value", "unit", "reason"}
        if unknown:
            raise CheckError(f"{where}: unknown key(s) {sorted(unknown)}")
        v = e.get("value")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise CheckError(f"{where}.value must be a finite number, got {v!r}")
        unit = e.get("unit")
        if not isinstance(unit, str) or not unit.strip():
            raise CheckError(f"{where}.unit must be a non-empty string")
        reason = e.get("reason")
        if not isinstance(reason, str) or not reason.strip():
            raise CheckError(f"{where}.reason must be a non-empty string")
        entries[name] = Threshold(name=name, value=float(v), unit=unit.strip(), reason=" ".join(reason.split()))
    return Thresholds(version=str(doc["version"]), entries=entries, source=source)


# --------------------------------------------------------------------------------------------
# Registry
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Check:
    """A registered check: ``name`` (dotted, group first), ``tier``, ``description`` (what is
    measured, one line) and ``func(ctx) -> value | (value, message)``."""

    name: str
    tier: str
    description: str
    func: Callable[["CheckContext"], Any] = field(repr=False)

    @property
    def group(self) -> str:
        return self.name.split(".", 1)[0]


_REGISTRY: dict[str, Check] = {}


def register_check(name: str, tier: str, description: str):
    """Decorator registering ``func(ctx)`` as the check ``name`` of ``tier`` ("ci" or "full")."""
    if tier not in TIERS:
        raise CheckError(f"tier must be one of {TIERS}, got {tier!r}")

    def deco(func):
        if name in _REGISTRY and _REGISTRY[name].func is not func:
            raise CheckError(f"check '{name}' is already registered")
        _REGISTRY[name] = Check(name=name, tier=tier, description=description, func=func)
        return func

    return deco


def registered_checks() -> dict[str, Check]:
    """All registered checks (name -> Check), in registration order (the catalogue is loaded)."""
    from fidelity.checks import catalogue  # noqa: F401 - registers the catalogue

    return dict(_REGISTRY)


def select_checks(tier: str = "ci", only: Iterable[str] | None = None,
                  checks: Mapping[str, Check] | None = None) -> list[Check]:
    """Checks of ``tier`` (and cheaper tiers), optionally restricted to names matching ``only``.

    ``only`` items are exact names or shell patterns (``conservation.*``). With ``only`` the tier
    filter still applies unless ``tier == "full"``; a pattern that matches no check of the tier
    is an error (naming it), so typos do not silently run nothing.
    """
    if tier not in TIERS:
        raise CheckError(f"--tier must be one of {', '.join(TIERS)}, got '{tier}'")
    allowed = TIERS[: TIERS.index(tier) + 1]
    pool = [c for c in (registered_checks() if checks is None else checks).values() if c.tier in allowed]
    if not only:
        return pool
    chosen: list[Check] = []
    for pat in only:
        hits = [c for c in pool if fnmatch.fnmatchcase(c.name, pat)]
        if not hits:
            names = [c.name for c in pool]
            close = [n for n in names if pat.split("*")[0] and n.startswith(pat.split("*")[0].split(".")[0])]
            hint = f"; checks in this group: {', '.join(close[:8])}" if close else ""
            raise CheckError(f"--only '{pat}' matches no check of tier '{tier}'{hint} "
                             "(list them with 'fidelity check --list --tier full')")
        chosen.extend(c for c in hits if c not in chosen)
    return chosen


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CheckResult:
    """Outcome of one check.

    name, tier : the check; value : measured value [unit] (nan on error/skip); threshold : the
    bound [unit]; passed : ``value <= threshold`` (False on error; True for a skip, which is not a
    failure); reason : why the bound (from thresholds.toml); seconds : wall time; unit;
    message : extra detail (the error text for an error, the cause of a skip); status : "PASS",
    "FAIL", "ERROR" or "SKIP".
    """

    name: str
    tier: str
    value: float
    threshold: float
    passed: bool
    reason: str
    seconds: float
    unit: str = ""
    message: str = ""
    status: str = "PASS"


class CheckContext:
    """What a check function receives: the tier being run and a memo of shared computations.

    ``ctx.shared(key, fn)`` returns ``fn()`` computed once per run of the catalogue (e.g. one
    trajectory feeding an energy and an angular-momentum check); an exception inside ``fn`` is
    re-raised for every check that needs it.
    """

    def __init__(self, tier: str = "ci"):
        self.tier = tier
        self._memo: dict[Any, Any] = {}
        self._tmp: tempfile.TemporaryDirectory | None = None

    def tmpdir(self) -> Path:
        """A scratch directory for this run of the catalogue (removed by :meth:`close`)."""
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="fidelity-check-")
        return Path(self._tmp.name)

    def close(self) -> None:
        """Remove the scratch directory and drop the memo."""
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
        self._memo.clear()

    def shared(self, key, fn: Callable[[], Any]):
        if key not in self._memo:
            try:
                self._memo[key] = ("ok", fn())
            except CheckSkipped as exc:
                self._memo[key] = ("skip", exc)
            except Exception as exc:  # noqa: BLE001 - reported per check
                self._memo[key] = ("err", exc)
        kind, val = self._memo[key]
        if kind == "ok":
            return val
        raise val


def _run_one(check: Check, thr: Threshold, ctx: CheckContext) -> CheckResult:
    t0 = time.perf_counter()
    message, status = "", "PASS"
    try:
        out = check.func(ctx)
        if isinstance(out, tuple):
            value, message = float(out[0]), str(out[1])
        else:
            value = float(out)
        passed = math.isfinite(value) and value <= thr.value
        status = "PASS" if passed else "FAIL"
    except CheckSkipped as exc:
        value, passed, status, message = math.nan, True, "SKIP", str(exc)
    except Exception as exc:  # noqa: BLE001 - a crashing check is a failed check, the run goes on
        value, passed, status = math.nan, False, "ERROR"
        message = f"{type(exc).__name__}: {exc}"
        if os.environ.get("FIDELITY_DEBUG"):
            traceback.print_exc()
    return CheckResult(name=check.name, tier=check.tier, value=value, threshold=thr.value, passed=passed,
                       reason=thr.reason, seconds=time.perf_counter() - t0, unit=thr.unit, message=message,
                       status=status)


def run_checks(checks: Iterable[Check], thresholds: Thresholds | None = None, tier: str = "ci",
               progress: Callable[[CheckResult], None] | None = None) -> list[CheckResult]:
    """Run ``checks`` in order against ``thresholds`` (default: the packaged file).

    Every check is looked up in the thresholds first, so a missing entry fails before any work.
    ``progress(result)`` is called after each check.
    """
    checks = list(checks)
    thr = load_thresholds() if thresholds is None else thresholds
    bounds = {c.name: thr[c.name] for c in checks}
    ctx = CheckContext(tier)
    results = []
    try:
        for c in checks:
            r = _run_one(c, bounds[c.name], ctx)
            results.append(r)
            if progress is not None:
                progress(r)
    finally:
        ctx.close()
    return results


# --------------------------------------------------------------------------------------------
# Reporting
# --------------------------------------------------------------------------------------------


def _fmt(v: float) -> str:
    if v is None or not math.isfinite(v):
        return "-"
    if v == 0.0:
        return "0"
    if 1e-3 <= abs(v) < 1e4:
        return f"{v:.5g}"
    return f"{v:.3e}"


def format_table(results: list[CheckResult], thresholds: Thresholds | None = None) -> str:
    """Plain-text table: name, value, threshold, unit, PASS/FAIL/ERROR/SKIP, time; then a summary
    line and the message of every check that did not pass (or was skipped)."""
    head = ("check", "value", "threshold", "unit", "result", "time [s]")
    rows = [(r.name, _fmt(r.value), _fmt(r.threshold), r.unit, r.status, f"{r.seconds:.2f}") for r in results]
    w = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h) for i, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w[i]) if i in (0, 3, 4) else c.rjust(w[i])  # noqa: E731
                                   for i, c in enumerate(cells)).rstrip()
    out = [line(head), "  ".join("-" * x for x in w)]
    out += [line(row) for row in rows]
    n = {s: sum(r.status == s for r in results) for s in ("PASS", "FAIL", "ERROR", "SKIP")}
    total = sum(r.seconds for r in results)
    ver = f" (thresholds version {thresholds.version})" if thresholds is not None else ""
    out.append("")
    out.append(f"{len(results)} checks: {n['PASS']} passed, {n['FAIL']} failed, {n['ERROR']} errors, "
               f"{n['SKIP']} skipped in {total:.1f} s{ver}")
    for r in results:
        if r.status == "FAIL":
            out.append(f"FAIL  {r.name}: {_fmt(r.value)} > {_fmt(r.threshold)} {r.unit} -- bound: {r.reason}"
                       + (f" [{r.message}]" if r.message else ""))
        elif r.status in ("ERROR", "SKIP"):
            out.append(f"{r.status:<5} {r.name}: {r.message}")
    return "\n".join(out)


def write_junit(results: list[CheckResult], path: str | os.PathLike, *, tier: str = "ci",
                thresholds: Thresholds | None = None) -> Path:
    """Write a JUnit XML report (one ``testsuite`` "fidelity.check.<tier>", one ``testcase`` per
    check with classname ``fidelity.check.<group>``; ``failure`` for a threshold violation,
    ``error`` for a crashed check, ``skipped`` for a skip). Written atomically."""
    n_fail = sum(r.status == "FAIL" for r in results)
    n_err = sum(r.status == "ERROR" for r in results)
    n_skip = sum(r.status == "SKIP" for r in results)
    total = sum(r.seconds for r in results)
    counts = {"tests": str(len(results)), "failures": str(n_fail), "errors": str(n_err),
              "skipped": str(n_skip), "time": f"{total:.3f}"}
    root = ET.Element("testsuites", {"name": "fidelity check", **counts})
    suite = ET.SubElement(root, "testsuite", {
        "name": f"fidelity.check.{tier}", **counts,
        "timestamp": datetime.now(timezone.utc).replace(microsecond=0).isoformat(),
        "hostname": socket.gethostname()})
    props = ET.SubElement(suite, "properties")
    for k, v in (("tier", tier), ("thresholds_version", thresholds.version if thresholds else ""),
                 ("thresholds_source", thresholds.source if thresholds else ""),
                 ("python", platform.python_version()), ("platform", platform.platform())):
        ET.SubElement(props, "property", {"name": k, "value": v})
    for r in results:
        case = ET.SubElement(suite, "testcase", {"classname": f"fidelity.check.{r.name.split('.', 1)[0]}",
                                                 "name": r.name, "time": f"{r.seconds:.3f}"})
        detail = (f"value = {r.value!r} {r.unit}; threshold = {r.threshold!r} {r.unit}; tier = {r.tier}\n"
                  f"reason: {r.reason}" + (f"\n{r.message}" if r.message else ""))
        if r.status == "FAIL":
            ET.SubElement(case, "failure", {"message": f"{_fmt(r.value)} > {_fmt(r.threshold)} {r.unit}",
                                            "type": "ThresholdExceeded"}).text = detail
        elif r.status == "ERROR":
            ET.SubElement(case, "error", {"message": r.message, "type": "CheckError"}).text = detail
        elif r.status == "SKIP":
            ET.SubElement(case, "skipped", {"message": r.message})
        ET.SubElement(case, "system-out").text = detail
    path = Path(path)
    with atomic_path(path) as tmp:
        ET.ElementTree(root).write(tmp, encoding="utf-8", xml_declaration=True)
    return path


def print_progress(stream=None) -> Callable[[CheckResult], None]:
    """A progress callback printing one short line per finished check (to stderr by default)."""
    stream = sys.stderr if stream is None else stream

    def cb(r: CheckResult) -> None:
        stream.write(f"  {r.status:<5} {r.name} ({r.seconds:.1f} s)\n")
        stream.flush()

    return cb
